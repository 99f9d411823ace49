"""The estimator FMU: FMI conformance, start values, sensors (noise, sample-and-hold, seed),
FMU state, parameter checks."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from tests.fmus.estimator.loop import run
from tests.fmus.plant.fmu_driver import Slave

VARIANTS = pytest.mark.parametrize("variant", [0, 1], ids=["cf", "full"])


def test_validates(fmus):
    assert validate_fmu(str(fmus["estimator"])) == []


@VARIANTS
def test_start_values_are_the_outputs(fmus, variant):
    q0 = [0.1, -0.2, 0.3, 0.01, -0.02, 0.05, -0.04]
    start = {"load_estimator": variant, "L1_guess": 0.8, **{f"q_hat_start[{i + 1}]": v for i, v in enumerate(q0)}}
    s = Slave(fmus["estimator"], start)
    s.initialize()
    np.testing.assert_array_equal(s.array("q_hat", 7), q0)
    assert s.get("L1_hat")[0] == 0.8
    n = int(s.fmu.getInteger([s.vr["n_x"]])[0])
    assert n == (11 if variant == 0 else 15)
    P = s.get(*[f"P[{i + 1}]" for i in range(n * n)]).reshape(n, n)
    assert P[-1, -1] == 0.01 and np.count_nonzero(P - np.diag(np.diag(P))) == 0
    s.close()


@VARIANTS
def test_rest_is_a_fixed_point_without_noise(fmus, variant):
    """Sensors reading rest (the inputs' start values) keep a rest estimate exactly at rest."""
    s = Slave(fmus["estimator"], {"load_estimator": variant, "noise_on": False})
    s.initialize()
    s.step(300)
    assert np.abs(s.array("q_hat", 7)).max() < 1e-15
    assert np.abs(s.array("qd_hat", 7)).max() < 1e-15
    assert s.get("L1_hat")[0] == pytest.approx(0.75, abs=1e-15)
    s.close()


def _held(s, k):
    rows = []
    for i in range(k):
        s.fmu.doStep(i * 1e-3, 1e-3)
        rows.append(s.array("z_held", 12))
    return np.array(rows)


def test_sample_and_hold_per_stream(fmus):
    """Constant inputs: each held value changes exactly at its stream's sample instants."""
    s = Slave(fmus["estimator"], {"rate_fc": 100.0, "rate_mag": 10.0, "rate_imu": 500.0})
    s.initialize()
    z = _held(s, 1000)
    s.close()
    for col, period in ((0, 10), (3, 10), (5, 100), (6, 2), (11, 2)):
        changed = np.nonzero(np.diff(z[:, col]))[0] + 1
        np.testing.assert_array_equal(changed, np.arange(period, 1000, period))


def test_noise_statistics(fmus):
    s = Slave(fmus["estimator"], {"euler_platform[3]": 0.3, "sigma_yaw": 0.02, "sigma_acc": 0.05, "rate_mag": 1000.0})
    s.initialize()
    z = _held(s, 4000)
    s.close()
    assert np.mean(z[:, 5]) == pytest.approx(0.3, abs=0.002)
    assert np.std(z[:, 5]) == pytest.approx(0.02, rel=0.05)
    assert np.std(z[:, 8]) == pytest.approx(0.05, rel=0.05)
    assert abs(np.corrcoef(z[:, 5], z[:, 8])[0, 1]) < 0.06


@VARIANTS
def test_same_seed_same_numbers(fmus, variant):
    def go(seed):
        r = run(fmus, 0.3, {"load_estimator": variant, "seed": seed}, every=50)
        return np.c_[r.q_hat, r.qd_hat, r.L1_hat]

    a, b, c = go(7), go(7), go(8)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-6


@VARIANTS
def test_fmu_state_replays_the_noise(fmus, variant):
    s = Slave(fmus["estimator"], {"load_estimator": variant, "euler_platform[1]": 0.05})
    s.initialize()
    s.step(150)
    state = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(state)
    s.step(120, t0=0.15)
    first = np.r_[s.array("q_hat", 7), s.array("z_held", 12), s.get("L1_hat")]
    for snap in (state, s.fmu.deSerializeFMUstate(blob)):
        s.fmu.setFMUstate(snap)
        s.step(120, t0=0.15)
        np.testing.assert_array_equal(np.r_[s.array("q_hat", 7), s.array("z_held", 12), s.get("L1_hat")], first)
        s.fmu.freeFMUstate(snap)
    s.close()


@pytest.mark.parametrize("mode", [2, 3])
def test_fmu_state_keeps_the_held_transition(fmus, mode):
    """P_propagation 2 and 3: a state saved between two corrections (step 155; the fc stream
    corrects every 10 steps) restores the held transition (2) or the open interval (3) with it:
    the same P and estimate after."""
    s = Slave(fmus["estimator"], {"load_estimator": 0, "P_propagation": mode, "euler_platform[1]": 0.05})
    s.initialize()
    s.step(155)
    state = s.fmu.getFMUstate()
    s.step(120, t0=0.155)
    first = np.r_[s.array("q_hat", 7), s.array("P", 121), s.get("L1_hat")]
    s.fmu.setFMUstate(state)
    s.step(120, t0=0.155)
    np.testing.assert_array_equal(np.r_[s.array("q_hat", 7), s.array("P", 121), s.get("L1_hat")], first)
    s.fmu.freeFMUstate(state)
    s.close()


@pytest.mark.parametrize(
    "values, expected",
    [
        ({"f_lpf": 500.0}, "f_lpf = 500 must be below half the IMU sample rate rate_imu = 1000"),
        ({"rate_mag": 0.0}, "rate_mag = 0 must be greater than 0"),
        ({"alpha_cf": 1.5}, "alpha_cf = 1.5 is outside [0, 1]"),
        ({"load_estimator": 2}, "load_estimator = 2 is outside [0, 1]"),
    ],
)
def test_bad_parameters_are_refused_with_their_names(fmus, values, expected):
    s = Slave(fmus["estimator"])
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.set(values)
        s.fmu.exitInitializationMode()
    assert any(expected in msg for _, _, msg in s.messages), s.messages
    s.fmu.freeInstance()


def test_undersampled_stream_is_reported_once(fmus):
    s = Slave(fmus["estimator"], {"rate_imu": 2000.0})
    s.initialize()
    s.step(20)
    warnings = [m for _, _, m in s.messages if "rate_imu = 2000" in m]
    assert len(warnings) == 1 and "one sample per step" in warnings[0]
    s.close()


def test_tilt_conversion_inverts_the_load_frame(fmus):
    """An IMU reading gravity in a tilted load frame R3 = R2 Rx(q6) Ry(q7), with the platform
    estimate at the true R2 and the gyro consistent with qd, gives back q6, q7, qd6, qd7."""
    from fmus.plant.twin import PlantTwin

    q = np.array([0.1, -0.15, 0.3, 0.05, -0.04, 0.2, -0.25])
    qd = np.array([0.2, -0.1, 0.05, 0.3, -0.2, 0.4, -0.3])
    kin = PlantTwin().kinematics(q, qd)
    start = {
        "noise_on": False,
        **{f"q_hat_start[{i + 1}]": v for i, v in enumerate(q)},
        **{f"qd_hat_start[{i + 1}]": v for i, v in enumerate(qd)},
    }
    for i in range(3):
        start[f"imu_load_acc[{i + 1}]"] = kin["R_load"][2, i] * 9.81  # R3^T (0, 0, g)
        start[f"imu_load_gyro[{i + 1}]"] = kin["imu_load_gyro"][i]
        start[f"euler_platform[{i + 1}]"] = kin["euler_platform"][i]
        start[f"v_platform_body[{i + 1}]"] = kin["v_platform_body"][i]
    s = Slave(fmus["estimator"], start)
    s.initialize()
    s.step(1, h=1e-6)
    np.testing.assert_allclose(s.array("q_load_cf", 2), q[5:], atol=1e-5)
    np.testing.assert_allclose(s.array("qd_load_cf", 2), qd[5:], atol=1e-4)
    np.testing.assert_allclose(s.array("q_hat", 7)[5:], q[5:], atol=1e-5)
    s.close()
