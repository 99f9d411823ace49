"""Acceptance: the linear prediction of the dominant decay rate meets the nonlinear simulation."""

from __future__ import annotations

import pytest

from controllers import TABLE_I, build_controller
from slungload.analysis.prediction import predict_and_measure


@pytest.mark.parametrize(
    "preset,law", [("sim-fl", "composite"), ("sim-fl", "superposition"), ("sim-pd-integral", "composite")], ids=str
)
def test_decay_rate_of_the_dominant_mode_within_5_percent(twin, preset, law):
    """Scenario 2 scaled to 1 %, twin RK4 at 1 kHz, law in ZOH, 20 s. Measured: modal rate
    within 1e-4 of the prediction, the model-free envelope within 0.3 % (CA-FL 0.3367 1/s
    predicted, 0.3376 from the peaks of |q|)."""
    r = predict_and_measure(twin, build_controller(preset, law=law), TABLE_I["scenario-2"], scale=0.01, T=20.0, dt=1e-3)
    assert abs(r["modal_rel_error"]) <= 0.05
    assert abs(r["modal_rel_error"]) <= 1e-3
    if "envelope_rel_error" in r:
        assert abs(r["envelope_rel_error"]) <= 0.05
