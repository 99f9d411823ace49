"""Estimation quality with the plant FMU in the loop (uncontrolled swing from scenario 2,
noise on): Fig 13's cable length, P stays symmetric positive definite, RMS errors of both load
estimators.  The figures themselves are printed by ``python benchmarks/bench_estimator.py``."""

from __future__ import annotations

import numpy as np
import pytest

from tests.fmus.estimator.loop import run, time_to_converge

L1_TRUE = 0.75
#: Run length per variant: the full EKF's L1 converges in about 10 s, the platform EKF's in 1 s.
STOP = {0: 10.0, 1: 25.0}
LONG = 60.0
VARIANTS = pytest.mark.parametrize("variant", [0, 1], ids=["cf", "full"])

_runs: dict = {}


def _run(fmus, variant, guess, stop, with_P=False):
    key = (variant, guess, stop, with_P)
    if key not in _runs:
        _runs[key] = run(
            fmus, stop, {"load_estimator": variant, "L1_guess": guess}, every=100 if with_P else 10, with_P=with_P
        )
    return _runs[key]


@VARIANTS
@pytest.mark.parametrize("guess", [0.65, 0.75, 0.85])
def test_fig13_cable_length_converges(fmus, variant, guess):
    r = _run(fmus, variant, guess, STOP[variant])
    t_conv = time_to_converge(r.t, r.L1_hat, L1_TRUE, 0.01)
    assert t_conv < STOP[variant] - 2.0, f"L1_hat did not settle within 1 cm: {r.L1_hat[-1]}"
    assert abs(r.L1_hat[-1] - L1_TRUE) < 0.01


@VARIANTS
def test_covariance_stays_symmetric_positive_definite(fmus, variant):
    r = _run(fmus, variant, L1_TRUE, LONG, with_P=True)
    assert len(r.P) == int(LONG * 10)
    for P in r.P:
        np.testing.assert_array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0.0


def test_rms_errors_of_both_load_estimators(fmus):
    """After 10 s, both EKFs track the platform; for the load, eq 33 fails where the full EKF
    succeeds. An ideal pendulum's accelerometer reads the specific force along its cable, so
    the accelerometer tilt of eq 33 stays near zero whatever the swing (and alpha = 0.4 at
    1 kHz leaves the gyro a 2 ms memory): eq 33's q6, q7 error is as large as the swing."""
    rms = {}
    for variant in (0, 1):
        r = _run(fmus, variant, L1_TRUE, LONG, with_P=True)
        rms[variant] = r.rms(10.0)
    swing = np.sqrt(np.mean(r.q[r.t >= 10.0] ** 2, axis=0))
    (eq_cf, eqd_cf), (eq_full, eqd_full) = rms[0], rms[1]
    assert eq_cf[:5].max() < 0.02 and eq_full.max() < 0.005
    assert eqd_cf[:5].max() < 0.05 and eqd_full.max() < 0.03
    assert np.all(eq_cf[5:] > 0.5 * swing[5:])  # eq 33 does not see the swing
    assert np.all(eq_full[5:] < 0.05 * swing[5:])  # the full EKF does
    assert np.all(eqd_cf[5:] < 0.1)  # the gyro gives the rates


def test_slow_magnetometer_slows_q3(fmus):
    """Paper VI.A: yaw is corrected only at the magnetometer's rate, so q3 converges slowest."""

    def rms_q3(rate):
        r = run(fmus, 10.0, {"rate_mag": rate})
        e = (r.q_hat[:, 2] - r.q[:, 2])[r.t >= 5.0]
        return np.sqrt(np.mean(e**2))

    assert rms_q3(2.0) > 1.5 * rms_q3(100.0)


#: P_propagation 1 (discrete, one Jacobian per step) against 0 (the Riccati equation by RK4,
#: F at every stage) over 5 s: measured max relative difference of diag(P) 0.29 % (platform EKF)
#: and 1.08 % (full EKF), of q_hat 2.1e-5 and 9.3e-5 rad, of L1_hat 6.3e-5 and 2.7e-4 m; the
#: bounds are about twice those. Dropping Van Loan's terms of Qd or Phi's second order moves
#: them by far more.
DISCRETE_VS_RK4 = {0: (0.006, 5e-5, 1.5e-4), 1: (0.02, 2e-4, 6e-4)}


@VARIANTS
def test_discrete_covariance_agrees_with_the_riccati_rk4(fmus, variant):
    r = {m: run(fmus, 5.0, {"load_estimator": variant, "P_propagation": m}, every=100, with_P=True) for m in (0, 1)}
    d0 = np.array([np.diag(P) for P in r[0].P])
    d1 = np.array([np.diag(P) for P in r[1].P])
    p_tol, q_tol, l_tol = DISCRETE_VS_RK4[variant]
    assert np.max(np.abs(d1 - d0) / d0) < p_tol
    assert np.abs(r[0].q_hat - r[1].q_hat).max() < q_tol
    assert np.abs(r[0].L1_hat - r[1].L1_hat).max() < l_tol
    for P in r[1].P:
        np.testing.assert_array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0.0


@VARIANTS
def test_riccati_rk4_still_converges(fmus, variant):
    r = run(fmus, STOP[variant], {"load_estimator": variant, "L1_guess": 0.65, "P_propagation": 0})
    assert abs(r.L1_hat[-1] - L1_TRUE) < 0.01


#: P_propagation 2 (the transition of P held from the step of the last correction) against 1 over
#: 5 s of the swing, platform EKF (corrections at 100 Hz, so the transition is held over 10 steps):
#: measured max relative difference of diag(P) 2.5 %, of q_hat 1.9e-4 rad, of L1_hat 6.0e-4 m;
#: the bounds are about twice those. The full EKF corrects at every step (IMU), so 2 is 1.
HELD_VS_PER_STEP = (0.05, 4e-4, 1.2e-3)


@VARIANTS
def test_held_transition_agrees_with_the_per_step_one(fmus, variant):
    r = {m: run(fmus, 5.0, {"load_estimator": variant, "P_propagation": m}, every=100, with_P=True) for m in (1, 2)}
    if variant == 1:
        for a, b in zip(r[1].P, r[2].P):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(r[1].q_hat, r[2].q_hat)
        np.testing.assert_array_equal(r[1].L1_hat, r[2].L1_hat)
        return
    d1 = np.array([np.diag(P) for P in r[1].P])
    d2 = np.array([np.diag(P) for P in r[2].P])
    p_tol, q_tol, l_tol = HELD_VS_PER_STEP
    assert 0.0 < np.max(np.abs(d2 - d1) / d1) < p_tol
    assert np.abs(r[1].q_hat - r[2].q_hat).max() < q_tol
    assert np.abs(r[1].L1_hat - r[2].L1_hat).max() < l_tol
    for P in r[2].P:
        np.testing.assert_array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0.0


#: P_propagation 3 (P over each correction interval in one transition, the default) against 1
#: over 5 s of the swing, platform EKF, P sampled one step after a correction (mode 1's P is then
#: 1 ms further propagated, mode 3's is that of the correction): measured max relative
#: difference of diag(P) 2.1 %, of q_hat 1.5e-5 rad, of L1_hat 1.4e-4 m; the bounds
#: are about twice those. The full EKF corrects at every step (IMU) and propagates as 1 under 3.
INTERVAL_VS_PER_STEP = (0.04, 3e-5, 3e-4)


@VARIANTS
def test_interval_transition_agrees_with_the_per_step_one(fmus, variant):
    r = {
        m: run(fmus, 5.0, {"load_estimator": variant, "P_propagation": m}, every=100, with_P=True, offset=1)
        for m in (1, 3)
    }
    if variant == 1:
        for a, b in zip(r[1].P, r[3].P):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(r[1].q_hat, r[3].q_hat)
        np.testing.assert_array_equal(r[1].L1_hat, r[3].L1_hat)
        return
    d1 = np.array([np.diag(P) for P in r[1].P])
    d3 = np.array([np.diag(P) for P in r[3].P])
    p_tol, q_tol, l_tol = INTERVAL_VS_PER_STEP
    assert 0.0 < np.max(np.abs(d3 - d1) / d1) < p_tol
    assert np.abs(r[1].q_hat - r[3].q_hat).max() < q_tol
    assert np.abs(r[1].L1_hat - r[3].L1_hat).max() < l_tol
    for P in r[3].P:
        np.testing.assert_array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0.0


@pytest.mark.parametrize("rates", [{}, {"rate_fc": 2.0, "rate_mag": 2.0}], ids=["default", "slow"])
def test_interval_transition_holds_P_between_corrections(fmus, rates):
    """P_propagation 3: P changes only at the steps with a correction (every 10th, fc at 100 Hz)
    or, without one, after 10 steps (the series' interval is capped; one correction in 0.1 s at
    2 Hz)."""
    r = run(fmus, 0.1, {"load_estimator": 0, "P_propagation": 3, **rates}, every=1, with_P=True)
    changed = [k for k in range(1, len(r.P)) if not np.array_equal(r.P[k], r.P[k - 1])]
    assert changed == list(range(10, len(r.P), 10))


@pytest.mark.parametrize("mode", [2, 3])
def test_held_transition_keeps_the_covariance_positive_definite(fmus, mode):
    """P_propagation 2 and 3 over the long run of the platform EKF (the one they change)."""
    r = run(fmus, LONG, {"load_estimator": 0, "P_propagation": mode}, every=100, with_P=True)
    assert len(r.P) == int(LONG * 10)
    for P in r.P:
        np.testing.assert_array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0.0
    assert abs(r.L1_hat[-1] - L1_TRUE) < 0.01
