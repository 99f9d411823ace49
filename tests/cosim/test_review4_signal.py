"""review4: failing test: with logging off, a SIGTERM that lands while the KPIs' tap is flushed is held until the run's end."""

import os
import signal

import pytest

from cosim import errors
from cosim.kpi import FullRateRecorder
from cosim.run import run_scenario

__all__: list[str] = []

SCENARIO = """name: pyonly
simulation: {duration: 20.0, step: 0.001}
controller: {name: none}
system:
  remove: [plant, estimator, actuator]
  blocks:
    gain: {python: gain, options: {size: 1, gain: 2.0}}
logging: {rate: 0}
"""


def test_a_signal_during_a_tap_flush_ends_a_run_without_logging(tmp_path, monkeypatch):
    """A signal inside a finalizing call (Tap.flush) waits in ``pending`` and is raised by the
    logger after the next logged instant; with logging rate 0 there is none, so the run went on
    to its end (20 000 steps here, 1e9 s for a long run) and only then said 'interrupted'.
    The run must end soon after the flush (here within a chunk of 512 steps)."""
    take = FullRateRecorder._take
    sent = []

    def take_and_signal(self, t, rows):
        if not sent:
            sent.append(float(t[-1]))
            os.kill(os.getpid(), signal.SIGTERM)  # delivered in this frame: under Tap.flush
        take(self, t, rows)

    monkeypatch.setattr(FullRateRecorder, "_take", take_and_signal)
    scenario = tmp_path / "s.yaml"
    scenario.write_text(SCENARIO)
    with pytest.raises(errors.Interrupted) as info:
        run_scenario(scenario, tmp_path / "out")
    outcome = info.value.outcome
    assert sent == [pytest.approx(0.511, abs=1e-12)]  # the first chunk's flush
    assert outcome.kpis["status"] == "interrupted"
    assert outcome.result.timing.macro_steps <= 2 * 512
