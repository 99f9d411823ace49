"""The estimator under the closed loop's inputs: a large, fast-changing wrench.

The open-loop tests (test_estimation.py) drive the estimator with zero wrench.  In the loop the
actuator's wrench sits at its limit at first and changes by tens of newtons between steps;
these tests step the plant and the estimator FMUs with such wrenches (no orchestrator) and check
that the estimate tracks the plant.  They reproduce, at the FMU level, the closed-loop failure of
the Fig 13 scenarios (there the full EKF's L1_hat fell to 0.06 m): before the fixes, under the
saturated PD below the full EKF's L1_hat jumped to 1.1-1.3 m and then to 0.59 m within 0.5 s,
its joint errors were 1 to 4 cm, and the alternating wrench moved an exact model 0.26 rad
off the truth within 20 ms.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.fmus.estimator.loop import SCENARIO2, AlternatingWrench, SaturatedPlatformPD, run, time_to_converge

L1_TRUE = 0.75
STOP = 4.0


def test_wrench_timing_keeps_an_exact_model_exact(fmus):
    """Full EKF started at the truth, noise off: its model is the plant's, so the estimate must
    stay on the truth whatever the wrench does.  A wrench that jumps by 40 N every step tells
    the right timing from the wrong one: the plant's IMU output at t reports the accelerations
    of the wrench held over [t - h, t], and predicting it with the new input u(t) (as the
    estimator did) threw q3 and q6 off by 0.26 rad in 20 ms."""
    start = {f"q_hat_start[{i + 1}]": v for i, v in enumerate(SCENARIO2)}
    r = run(fmus, 0.5, {"load_estimator": 1, "noise_on": False, **start}, every=10, wrench=AlternatingWrench())
    assert np.ptp(r.u[:, 0]) == pytest.approx(40.0)
    np.testing.assert_allclose(r.q_hat, r.q, atol=1e-7)
    np.testing.assert_allclose(r.qd_hat, r.qd, atol=1e-6)
    np.testing.assert_allclose(r.L1_hat, L1_TRUE, atol=1e-7)


_runs: dict = {}


def _pd_run(fmus, variant, guess):
    key = (variant, guess)
    if key not in _runs:
        _runs[key] = run(
            fmus,
            STOP,
            {"load_estimator": variant, "L1_guess": guess},
            every=10,
            with_P=True,
            wrench=SaturatedPlatformPD(),
        )
    return _runs[key]


@pytest.mark.parametrize("guess", [0.65, 0.85])
def test_full_ekf_tracks_under_a_saturated_pd(fmus, guess):
    """Full EKF from rest (the plant starts 0.2 rad away), noise on, a PD on the true platform
    position that saturates at first: every joint is tracked and L1_hat settles within 1 cm."""
    r = _pd_run(fmus, 1, guess)
    assert np.mean(np.abs(r.u[:, :2]).max(axis=1) >= 40.0) > 0.01  # the inputs saturate
    assert np.abs(np.diff(r.u[:, :2], axis=0)).max() > 1.0  # and change fast
    eq, eqd = r.rms(1.0)
    swing = np.sqrt(np.mean(r.q[r.t >= 1.0] ** 2, axis=0))
    assert eq[[0, 1, 3, 4, 5, 6]].max() < 0.002 and eq[2] < 0.01  # q3: 10 Hz magnetometer
    assert np.all(eq[5:] < 0.02 * swing[5:])  # the load, as it swings
    assert eqd.max() < 0.03
    assert time_to_converge(r.t, r.L1_hat, L1_TRUE, 0.01) < 2.0
    for P in r.P:
        assert np.linalg.eigvalsh(P).min() > 0.0


@pytest.mark.parametrize("guess", [0.65, 0.85])
def test_platform_ekf_tracks_the_platform_under_a_saturated_pd(fmus, guess):
    """Platform EKF (eqs 26-31): its platform joints are tracked under the same wrench (the
    process model applies J^T u in the platform's body frame, as the plant does).  Its model
    lacks the load, which swings here by 0.3 rad; the unmodelled forces leave L1_hat 1 to 1.5 cm
    short after 4 s."""
    r = _pd_run(fmus, 0, guess)
    eq, eqd = r.rms(1.0)
    assert eq[[0, 1, 3, 4]].max() < 0.005 and eq[2] < 0.01
    assert eqd[:5].max() < 0.1
    assert abs(r.L1_hat[-1] - L1_TRUE) < 0.025
