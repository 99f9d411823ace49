"""review4: failing tests of the MCAP log's readers on logs the writer writes (port named t, 0-based indices)."""

import numpy as np

from cosim.mcaplog import McapLogger, read_mcap, read_status, recover_mcap, result_from_log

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
