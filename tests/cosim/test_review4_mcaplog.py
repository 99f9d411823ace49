"""review4: failing tests of the MCAP log's readers on logs the writer writes (port named t, 0-based indices)."""

import numpy as np

from cosim.mcaplog import McapLogger, read_mcap, result_from_log

__all__: list[str] = []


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
