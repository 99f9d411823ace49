"""review4: failing test: the KPIs a log recomputes (recover's kpis.json) lack the run's termination."""

import numpy as np

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.kpi import FullRateRecorder, compute_kpis
from cosim.master import Master
from cosim.mcaplog import McapLogger, result_from_log
from cosim.system import System

__all__: list[str] = []


class _Ending(FunctionBlock):
    """A clock whose step asks to end the run once t >= 0.05 (as an FMU's terminateSimulation)."""

    def __init__(self):
        super().__init__("clock", 0.01, {}, {"tick": 1}, lambda t, u: {"tick": t})

    def advance(self, t, h):
        if t >= 0.05 - 1e-12:
            raise errors.TerminationRequested(t, "clock", "done early")
        super().advance(t, h)


def test_the_log_recomputes_the_kpis_of_a_terminated_run(tmp_path):
    """As cosim.run does it: the master logged to MCAP and watched by the KPIs' recorder; the KPIs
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
