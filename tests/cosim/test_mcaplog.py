"""Tests of cosim.mcaplog's encoding: block channels as ROS 1 rows, read back by ours and by mcap-ros1-support."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from cosim.mcaplog import McapLogger, decode_message, read_mcap, result_from_log

NAMES = ["plant.q[1]", "plant.q[2]", "plant.q[3]", "plant.m_load", "ctrl.F_x", "odd.der(x)", "odd.y"]


def _log(path, rows):
    log = McapLogger(path, NAMES)
    for t, sig in rows:
        log(t, sig)
    log.close()


def _rows(n=20, seed=0):
    rng = np.random.default_rng(seed)
    return [(0.02 * k, rng.normal(size=len(NAMES))) for k in range(n)]


def test_block_channels_are_ros1_rows_and_other_names_json(tmp_path):
    """A block whose name and port names the ros1msg language takes is binary (type ``cosim/<block>``);
    ``der(x)`` keeps its block JSON."""
    _log(tmp_path / "r.mcap", _rows(2))
    with open(tmp_path / "r.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    enc = {c.topic: (c.message_encoding, summary.schemas[c.schema_id].encoding) for c in summary.channels.values()}
    assert enc["/plant"] == ("ros1", "ros1msg") and enc["/ctrl"] == ("ros1", "ros1msg")
    assert enc["/odd"] == ("json", "jsonschema")
    assert {s.name for s in summary.schemas.values()} >= {"cosim/plant", "cosim/ctrl", "cosim.odd"}
    plant = next(summary.schemas[c.schema_id] for c in summary.channels.values() if c.topic == "/plant")
    assert plant.data.decode() == "float64 t\nfloat64[3] q\nfloat64 m_load"


@pytest.mark.parametrize("seed", [0, 1])
def test_values_read_back_bit_for_bit(tmp_path, seed):
    rows = _rows(30, seed)
    rows[3][1][0] = np.nan  # non-finite values are kept too
    rows[4][1][4] = -np.inf
    _log(tmp_path / "r.mcap", rows)
    log = read_mcap(tmp_path / "r.mcap")
    got = np.array([[m["t"], *m["q"], m["m_load"]] for m in log["/plant"]])
    want = np.array([[t, *s[:4]] for t, s in rows])
    assert got.tobytes() == want.tobytes()
    assert [m["F_x"] for m in log["/ctrl"]][4] == -np.inf
    assert [m["der(x)"] for m in log["/odd"]] == [s[5] for _, s in rows]
    _, result = result_from_log(tmp_path / "r.mcap")
    assert result.values.shape == (30, 7) and result.time.tobytes() == np.array([t for t, _ in rows]).tobytes()
    assert result["plant.q"].tobytes() == np.array([s[:3] for _, s in rows]).tobytes()


def test_a_third_party_ros1_decoder_reads_the_same(tmp_path):
    """mcap-ros1-support (the decoder a third-party Python reader uses) gives the same fields."""
    ros1 = pytest.importorskip("mcap_ros1.decoder")
    rows = _rows(5, 2)
    _log(tmp_path / "r.mcap", rows)
    ours = read_mcap(tmp_path / "r.mcap")
    theirs: dict[str, list] = {}
    with open(tmp_path / "r.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[ros1.DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=["/plant", "/ctrl"], log_time_order=False):
            theirs.setdefault(channel.topic, []).append(
                {f: list(getattr(msg, f)) if f == "q" else getattr(msg, f) for f in msg.__slots__}
            )
    assert theirs == {k: ours[k] for k in ("/plant", "/ctrl")}


def test_a_message_that_does_not_fit_its_schema_is_named(tmp_path):
    _log(tmp_path / "r.mcap", _rows(1))
    with open(tmp_path / "r.mcap", "rb") as fh:
        schema, channel, message = next(iter(make_reader(fh).iter_messages(topics=["/plant"])))
    with pytest.raises(
        ValueError, match="channel '/plant': a message of 16 bytes does not match its schema 'cosim/plant'"
    ):
        decode_message(schema, channel, message.data[:16])
    assert json.loads(json.dumps(decode_message(schema, channel, message.data)))["t"] == 0.0
