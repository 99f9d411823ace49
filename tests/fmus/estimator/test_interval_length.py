"""P_propagation 3 (the default) bounds its interval in steps, not in time.

estimator.c closes an interval without a correction after IV_MAX_STEPS = 10 steps because "the
third-order series needs |F| H small". With a 10 ms communication step and a 10 Hz flight
controller (5 Hz magnetometer) the interval is 10 steps = 0.1 s, and the one-transition series
over it is far off: the platform EKF's estimate leaves the reference (P_propagation 0, the
Riccati equation by RK4) by 0.1 rad, where P_propagation 1 (the same series, one step at a
time) stays within 5.3e-4 rad.
"""

from __future__ import annotations

import numpy as np

from tests.fmus.plant.fmu_driver import Slave

H = 0.01  # s, communication step
T_END = 2.0  # s
TOL = 1e-2  # rad: about twenty times P_propagation 1's distance to the reference


def q_hat_series(path, mode):
    s = Slave(
        path,
        {
            "load_estimator": 0,
            "P_propagation": mode,
            "euler_platform[1]": 0.05,
            "F_x": 1.0,
            "rate_fc": 10.0,
            "rate_mag": 5.0,
            "rate_imu": 1.0 / H,
            "f_lpf": 0.2 / H,
        },
    )
    s.initialize()
    out = []
    for k in range(round(T_END / H)):
        s.fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        out.append(s.array("q_hat", 7))
    s.close()
    return np.array(out)


def test_interval_propagation_follows_the_riccati_reference_at_10_ms_steps(fmus):
    ref = q_hat_series(fmus["estimator"], 0)
    per_step = np.abs(q_hat_series(fmus["estimator"], 1) - ref).max()
    assert per_step < 0.1 * TOL  # the reference and the per-step series agree
    interval = np.abs(q_hat_series(fmus["estimator"], 3) - ref).max()
    assert interval < TOL, f"P_propagation 3 is {interval:.3g} rad from the reference (1: {per_step:.3g})"
