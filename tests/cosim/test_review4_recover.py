"""review4: failing test: recovering a killed run with logging off reports nothing simulated though its KPIs' rows are there."""

import json

import numpy as np

from cosim.mcaplog import McapLogger, result_from_log
from cosim.run import recover_run

__all__: list[str] = []


def test_recover_with_logging_off_reports_how_far_the_run_got(tmp_path):
    """Logging rate 0: the log holds only the KPIs' rows (/cosim/full_rate). After a SIGKILL,
    recover rebuilds kpis.json from them, so the Recovery, the recovered status and timing.json
    must say how far the run got (t = 0.39 s, 39 macro steps of 0.01 s), not 'nothing', 0 s."""
    p = tmp_path / "run.mcap.partial"
    meta = {"name": "s", "step": "0.01", "duration": "1.0", "t0": "0.0", "run_id": "r1"}
    log = McapLogger(p, ["plant.x"], flush_every_s=0.1, metadata=meta)
    sink = log.full_rate_sink(["plant.x"])
    for c in range(4):
        t = 0.01 * np.arange(10 * c, 10 * c + 10)
        sink(t, 2.0 * t[:, None], None)
    killed = p.read_bytes()  # every chunk flushed (the sink's timed flushes); the end not written
    log.close()
    p.write_bytes(killed)
    rec = recover_run(tmp_path)
    _, result = result_from_log(tmp_path / "run.mcap")
    last = float(result.full_rate.record.time[-1])
    assert last == 0.01 * 39  # the log does hold the rows up to the kill
    assert rec.last_t == last
    assert result.status == "incomplete"
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["simulated_s"] == last
    assert timing["macro_steps"] == 39
