"""Tests of cosim.observe.mcaplog's encoding: block channels as ROS 1 rows, read back by ours and by mcap-ros1-support."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.master import Master
from cosim.observe.kpi import FullRateRecorder, compute_kpis
from cosim.observe.mcaplog import McapLogger, decode_message, read_mcap, read_status, recover_mcap, result_from_log
from cosim.system import System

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


def test_port_named_t_keeps_the_time_and_the_record(tmp_path):
    """A port named ``t`` (JSON fallback) must not overwrite the message's time: the reader's
    record keeps both the instants and the port's values."""
    p = tmp_path / "r.mcap"
    log = McapLogger(p, ["clock.t", "clock.x", "plant.y"])
    log(1.0, np.array([5.0, 2.0, 3.0]))
    log(2.0, np.array([7.0, 2.0, 3.0]))
    log.close()
    assert [m["t"] for m in read_mcap(p)["/clock"]] == [1.0, 2.0]
    _, result = result_from_log(p)
    assert result.values.shape == (2, 3)
    assert result["clock.t"].tolist() == [5.0, 7.0]


def test_zero_based_indexed_ports_read_back_under_their_names(tmp_path):
    """Ports ``y[0]``, ``y[1]`` (an FMU's 0-based vector) and a lone ``z[0]`` come back from the
    log under the names the master gave them, not renumbered from 1 or stripped of the index."""
    p = tmp_path / "r.mcap"
    names = ["c.y[0]", "c.y[1]", "d.z[0]", "e.w[2]", "e.w[3]"]
    log = McapLogger(p, names)
    log(0.0, np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    log.close()
    _, result = result_from_log(p)
    assert sorted(result.names) == sorted(names)
    for k, n in enumerate(names):
        assert result[n].tolist() == [float(k + 1)]


def _log_with_dropped_observer(path):
    """A log in which observer ``obs`` failed at t = 0.1 (its outputs NaN afterwards); returns the
    logger (not closed) and the bytes of the file as a SIGKILL at t = 0.39 would leave them."""
    log = McapLogger(path, ["plant.x", "obs.y"], flush_every_s=0.1)
    for k in range(10):
        log(0.01 * k, np.array([float(k), float(k)]))
    log.block_failed(0.1, "obs", "block 'obs' failed: boom")
    for k in range(10, 40):
        log(0.01 * k, np.array([float(k), np.nan]))
    return log, path.read_bytes()


def test_killed_run_with_a_dropped_observer_recovers_as_incomplete(tmp_path):
    """recover_mcap of a killed run must append its ``incomplete`` status: the observer's
    ``block_failed`` note on the status topic is not the run's final status."""
    log, killed = _log_with_dropped_observer(tmp_path / "k.mcap")
    log.close("ok")
    src = tmp_path / "killed.mcap"
    src.write_bytes(killed)
    with open(tmp_path / "fixed.mcap", "wb") as fh:
        info = recover_mcap(src, fh, {"status": "incomplete", "error": "killed"})
    assert info.status is not None and info.status["status"] == "incomplete"
    _, result = result_from_log(tmp_path / "fixed.mcap")
    assert (result.status, result.error) == ("incomplete", "killed")


def test_read_status_of_a_finalized_run_with_a_dropped_observer_is_its_final_status(tmp_path):
    """read_status returns the status close() wrote, not the first block_failed note."""
    p = tmp_path / "k.mcap"
    log, _ = _log_with_dropped_observer(p)
    log.close("ok")
    assert read_status(p) == {"status": "ok", "error": None, "t": 0.01 * 39}


def test_result_from_log_keeps_the_failed_blocks(tmp_path):
    """A log gives back the run's failed observers (so kpis.json rebuilt by recover lists
    ``failed_blocks`` as the run's own did)."""
    p = tmp_path / "k.mcap"
    log, _ = _log_with_dropped_observer(p)
    log.close("ok")
    _, result = result_from_log(p)
    assert [(f["block"], f["time"]) for f in result.failed_blocks] == [("obs", 0.1)]


class _Ending(FunctionBlock):
    """A clock whose step asks to end the run once t >= 0.05 (as an FMU's terminateSimulation)."""

    def __init__(self):
        super().__init__("clock", 0.01, {}, {"tick": 1}, lambda t, u: {"tick": t})

    def advance(self, t, h):
        if t >= 0.05 - 1e-12:
            raise errors.TerminationRequested(t, "clock", "done early")
        super().advance(t, h)


def test_the_log_recomputes_the_kpis_of_a_terminated_run(tmp_path):
    """As cosim.run.runner does it: the master logged to MCAP and watched by the KPIs' recorder; the KPIs
    recomputed from the finalized log (what `recover` writes as kpis.json) equal the run's own,
    ``terminated: {block, time, detail}`` included."""
    m = Master(System([_Ending()]), step=0.01, log_every=1)
    p = tmp_path / "run.mcap"
    log = McapLogger(p, m.names)
    m.listeners.append(log)
    rec = FullRateRecorder(m)
    rec.sinks.append(log.full_rate_sink(rec.names))
    log.before_flush.append(rec.tap.flush)
    result = m.run(n_steps=100)
    log.close(result.status, result.error)
    own = compute_kpis(rec.finish(result))
    assert own["status"] == "terminated" and own["terminated"]["block"] == "clock"
    _, from_log = result_from_log(p)
    assert np.array_equal(from_log.time, result.time)
    assert compute_kpis(from_log) == own


def test_a_port_named_t_in_a_ros1_channel_keeps_the_time(tmp_path):
    """In a ROS 1 channel too a port ``t`` is a field of its own (``t_``, named in the channel's
    metadata): the message's ``t`` is the time, result_from_log names the port ``clock.t``."""
    p = tmp_path / "r.mcap"
    log = McapLogger(p, ["clock.t", "clock.t_", "clock.y"])
    log(1.0, np.array([5.0, 6.0, 7.0]))
    log.close()
    with open(p, "rb") as fh:
        summary = make_reader(fh).get_summary()
    ch = next(c for c in summary.channels.values() if c.topic == "/clock")
    assert ch.message_encoding == "ros1"
    assert summary.schemas[ch.schema_id].data.decode() == "float64 t\nfloat64 t__\nfloat64 t_\nfloat64 y"
    assert read_mcap(p)["/clock"] == [{"t": 1.0, "t__": 5.0, "t_": 6.0, "y": 7.0}]
    _, result = result_from_log(p)
    assert result.names == ["clock.t", "clock.t_", "clock.y"] and result.values.tolist() == [[5.0, 6.0, 7.0]]


def _strict(data):
    """``data`` parsed as strict JSON (RFC 8259): a ``NaN`` or ``Infinity`` token raises."""

    def refuse(token):
        raise ValueError(f"not strict JSON: {token}")

    return json.loads(data, parse_constant=refuse)


def test_json_channels_are_strict_json_and_ros1_rows_keep_nan(tmp_path):
    """The project's JSON rule in the log: a JSON channel (``der(x)``'s block, the status, the
    statistics) writes a non-finite value as ``null`` (read back as NaN by result_from_log); the
    ROS 1 rows keep NaN and inf bit for bit."""
    p = tmp_path / "r.mcap"
    nan = np.frombuffer(np.uint64(0x7FF8000000000123).tobytes(), dtype=np.float64)[0]  # a NaN with a payload
    log = McapLogger(p, ["odd.der(x)", "odd.y", "plant.x", "plant.v"])
    log(0.0, np.array([np.nan, np.inf, nan, -np.inf]))
    log.block_failed(0.0, "obs", "block 'obs' failed: boom")
    log.close("ok")
    with open(p, "rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            if channel.message_encoding == "json":
                _strict(message.data)
    assert read_mcap(p)["/odd"] == [{"t": 0.0, "der(x)": None, "y": None}]
    row = read_mcap(p)["/plant"][0]
    assert np.array([row["x"], row["v"]]).tobytes() == np.array([nan, -np.inf]).tobytes()
    _, result = result_from_log(p)
    assert np.isnan(result["odd.der(x)"][0]) and np.isnan(result["odd.y"][0])


def test_a_statistics_message_with_nan_is_strict_json(tmp_path):
    p = tmp_path / "r.mcap"
    log = McapLogger(p, ["plant.x"])
    sink = log.full_rate_sink(["plant.x"])
    sink(np.array([0.0]), np.array([[1.0]]), {"names": ["plant.x"], "statistics": {"plant.x": {"max": np.nan}}})
    log.close()
    with open(p, "rb") as fh:
        (_, _, message), *_ = make_reader(fh).iter_messages(topics=["/cosim/statistics"])
    assert _strict(message.data) == {"t": 0.0, "names": ["plant.x"], "statistics": {"plant.x": {"max": None}}}
    _, result = result_from_log(p)
    assert np.isnan(result.full_rate.statistics["plant.x"]["max"])


@pytest.mark.parametrize("reserved", ["serialize", "deserialize", "serialize_numpy", "deserialize_numpy"])
def test_a_port_genpy_reserves_is_renamed_for_the_ros1_decoder(tmp_path, reserved):
    """A port ``serialize`` (a method of genpy's message class) is the field ``serialize_`` in the
    ros1msg schema, so mcap-ros1-support decodes the channel; our readers give the port's name back."""
    ros1 = pytest.importorskip("mcap_ros1.decoder")
    p = tmp_path / "r.mcap"
    log = McapLogger(p, [f"c.{reserved}", "c.in", "c.y"])
    log(0.5, np.array([1.0, 2.0, 3.0]))
    log.close()
    with open(p, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[ros1.DecoderFactory()])
        (_, channel, _, msg), *_ = reader.iter_decoded_messages(topics=["/c"])
    assert channel.message_encoding == "ros1"
    assert {f: getattr(msg, f) for f in msg.__slots__} == {"t": 0.5, f"{reserved}_": 1.0, "in_": 2.0, "y": 3.0}
    assert read_mcap(p)["/c"] == [{"t": 0.5, reserved: 1.0, "in": 2.0, "y": 3.0}]
    _, result = result_from_log(p)
    assert result.names == [f"c.{reserved}", "c.in", "c.y"] and result.values.tolist() == [[1.0, 2.0, 3.0]]
