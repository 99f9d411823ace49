"""The plant FMU: FMI conformance, energy conservation, equilibrium, errors, state handling."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmus.plant.twin import PlantTwin
from tests.fmus.plant.fmu_driver import Slave

SCENARIO2 = [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]


def q_start(values):
    return {f"q_start[{i + 1}]": v for i, v in enumerate(values)}


def test_validates(fmus):
    assert validate_fmu(str(fmus["plant"])) == []


def test_simulate_fmu_standalone(fmus):
    res = simulate_fmu(
        str(fmus["plant"]),
        stop_time=1.0,
        output_interval=1e-3,
        start_values=q_start(SCENARIO2),
        output=["q[1]", "q[6]", "E_total"],
    )
    assert len(res) == 1001
    assert res["q[1]"][0] == pytest.approx(0.15) and np.all(np.isfinite(res["q[6]"]))


def test_energy_drift_20s(fmus):
    """Zero input, zero damping, 1 ms communication steps, 2 RK4 substeps: the relative drift
    of the total energy over 20 s stays below 1e-8 (RK4's energy error at h = 0.5 ms on the
    fastest mode, 23.8 rad/s, is about 20000 * 2 * (w h)^6 / 72 = 1e-9)."""
    s = Slave(fmus["plant"], {**q_start(SCENARIO2), "n_substeps": 2})
    s.initialize()
    e0 = s.get("E_total")[0]
    s.step(20000)
    e1 = s.get("E_total")[0]
    s.close()
    assert abs(e1 - e0) / abs(e0) < 1e-8


def test_rest_is_an_equilibrium(fmus):
    s = Slave(fmus["plant"])
    s.initialize()
    s.step(1000)
    q, qd = s.array("q", 7), s.array("qd", 7)
    s.close()
    assert np.abs(q).max() == 0.0 and np.abs(qd).max() == 0.0


def test_outputs_match_twin(fmus):
    """Every output equals the twin's value of the same quantity at the FMU's final state."""
    tw = PlantTwin(backend="c")
    s = Slave(fmus["plant"], q_start(SCENARIO2))
    s.initialize()
    s.set({"F_x": 2.0, "F_y": -1.0, "tau_z": 0.3, "F_wind_platform[1]": 1.5, "a_suspension[2]": 0.4})
    s.step(500)
    q, qd = s.array("q", 7), s.array("qd", 7)
    kin = tw.kinematics(q, qd)
    for name in ("p_platform", "euler_platform", "v_platform_body", "imu_load_gyro"):
        np.testing.assert_allclose(s.array(name, 3), kin[name], rtol=1e-13, atol=1e-15)
    a = [0.0, 0.4, 0.0]
    qdd = tw.forward_dynamics(q, qd, [2.0, -1.0, 0.3], [1.5, 0, 0], [0, 0, 0], a)
    np.testing.assert_allclose(s.array("imu_load_acc", 3), tw.load_imu_acc(q, qd, qdd, a), rtol=1e-12, atol=1e-12)
    assert s.get("E_total")[0] == pytest.approx(tw.energy(q, qd), rel=1e-14)
    s.close()


def test_static_load_imu_reads_gravity(fmus):
    """At rest the load accelerometer reads +g along its z axis (specific force)."""
    s = Slave(fmus["plant"])
    s.initialize()
    np.testing.assert_allclose(s.array("imu_load_acc", 3), [0, 0, 9.81], atol=1e-12)
    s.close()


@pytest.mark.parametrize(
    "name, value, expected",
    [
        ("L1", 0.0, "L1 = 0 must be greater than 0"),
        ("m_load", -1.0, "m_load = -1 must be greater than 0"),
        ("m_hook", -0.5, "m_hook = -0.5 is outside [0, inf]"),
        ("I_platform[2]", float("nan"), "I_platform[2] = nan is not a finite number"),
    ],
)
def test_bad_parameter_is_refused_with_its_name(fmus, name, value, expected):
    s = Slave(fmus["plant"])
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.assert_set_refused({name: value}, expected)


def test_wrong_communication_point_is_reported_exactly(fmus):
    s = Slave(fmus["plant"])
    s.initialize()
    s.step(12)
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=0.013, communicationStepSize=1e-3)
    assert any(
        "expected communication point 0.0120000000000000 but was 0.0130000000000000" in msg for _, _, msg in s.messages
    ), s.messages
    s.fmu.freeInstance()


def test_call_order_is_enforced(fmus):
    s = Slave(fmus["plant"])
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    assert any("fmi2DoStep must not be called in state 'instantiated'" in m for _, _, m in s.messages)
    s.fmu.freeInstance()


def test_outputs_and_fixed_parameters_cannot_be_set(fmus):
    s = Slave(fmus["plant"])
    s.initialize()
    s.assert_set_refused({"q[1]": 1.0}, "q[1] is an output and cannot be set")
    s = Slave(fmus["plant"])
    s.initialize()
    s.assert_set_refused({"q_start[1]": 1.0}, "q_start[1] is a fixed parameter")


def test_fmu_state_restore_and_serialize_reproduce_bit_for_bit(fmus):
    s = Slave(fmus["plant"], q_start(SCENARIO2))
    s.initialize()
    s.step(300)
    state = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(state)
    s.step(200, t0=0.3)
    first = s.array("q", 7)
    s.fmu.setFMUstate(state)
    s.step(200, t0=0.3)
    np.testing.assert_array_equal(s.array("q", 7), first)
    restored = s.fmu.deSerializeFMUstate(blob)
    s.fmu.setFMUstate(restored)
    s.step(200, t0=0.3)
    np.testing.assert_array_equal(s.array("q", 7), first)
    s.fmu.freeFMUstate(state)
    s.fmu.freeFMUstate(restored)
    s.close()


def test_same_inputs_same_numbers(fmus):
    def run():
        s = Slave(fmus["plant"], q_start(SCENARIO2))
        s.initialize()
        s.step(400)
        out = s.array("q", 7)
        s.close()
        return out

    np.testing.assert_array_equal(run(), run())


def test_tunable_parameter_change_is_checked(fmus):
    s = Slave(fmus["plant"])
    s.initialize()
    s.set({"m_load": 14.0})
    with pytest.raises(FMICallException):
        s.set({"L2": -1.0})
    s.fmu.freeInstance()


@pytest.mark.parametrize("case", ["scenario2", "driven"])
def test_trajectory_matches_pinocchio_over_5s(fmus, case):
    """The FMU (generated sympy model, RK4 at 1 ms) against Pinocchio's independent rigid-body
    algorithms integrated by DOP853 at rtol = atol = 1e-12: max |q_fmu - q_ref| < 1e-6 rad
    over 5 s.  "driven" adds constant thrust, wind on platform and load, a suspension
    acceleration, a hook mass and joint damping."""
    from tests.reference.pinocchio_plant import PinocchioPlant

    params, inputs = {}, {}
    if case == "driven":
        params = {"m_hook": 0.8, "d_joint": (0.05,) * 7, "L1": 1.4}
        inputs = {
            "u": (3.0, -2.0, 0.4),
            "F_wind_platform": (1.5, 0.5, 0.0),
            "F_wind_load": (0.0, 0.8, 0.0),
            "a_suspension": (0.3, 0.0, 0.0),
        }
    ref = PinocchioPlant(params)
    t, q_ref, _ = ref.simulate(np.array(SCENARIO2), np.zeros(7), 5.0, 1e-3, **inputs)
    start = {**q_start(SCENARIO2), "n_substeps": 2}
    for key, val in params.items():
        if isinstance(val, tuple):
            start.update({f"{key}[{i + 1}]": v for i, v in enumerate(val)})
        else:
            start[key] = val
    s = Slave(fmus["plant"], start)
    s.initialize()
    u = inputs.get("u", (0.0, 0.0, 0.0))
    s.set({"F_x": u[0], "F_y": u[1], "tau_z": u[2]})
    for name in ("F_wind_platform", "F_wind_load", "a_suspension"):
        for i, v in enumerate(inputs.get(name, (0.0, 0.0, 0.0))):
            s.set({f"{name}[{i + 1}]": v})
    worst = 0.0
    for k in range(1, len(t)):
        s.step(1, t0=(k - 1) * 1e-3)
        worst = max(worst, float(np.abs(s.array("q", 7) - q_ref[k]).max()))
    s.close()
    assert worst < 1e-6, worst


def _rk4_step(tw, x, h, u, a):
    """One RK4 step of the twin's compiled forward dynamics, in the operations of
    fmus/common/solver.c (so the FMU's step must give the same numbers bit for bit)."""

    def f(y):
        return np.concatenate([y[7:], tw.forward_dynamics(y[:7], y[7:], u, a_suspension=a)])

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def test_step_reuses_end_terms_only_for_the_same_state_and_parameters(fmus):
    """The FMU reuses the factored M, h and J of a step's end for the next step's first stage:
    a step equals an RK4 step of the twin bit for bit, both when nothing changed in between and
    after a tunable parameter and the suspension acceleration changed (no stale terms)."""
    s = Slave(fmus["plant"], q_start(SCENARIO2))
    s.initialize()
    u = [2.0, -1.0, 0.3]
    s.set(dict(zip(("F_x", "F_y", "tau_z"), u)))
    s.step(20)
    for params, a in (({}, [0.0, 0.0, 0.0]), ({"L1": 0.8}, [0.0, 0.0, 0.5])):
        tw = PlantTwin(params)
        s.set({**params, "a_suspension[3]": a[2]})
        x0 = np.concatenate([s.array("q", 7), s.array("qd", 7)])
        s.step(1, t0=s.t)
        x1 = np.concatenate([s.array("q", 7), s.array("qd", 7)])
        np.testing.assert_array_equal(x1, _rk4_step(tw, x0, 1e-3, u, a))
        assert not np.array_equal(x1, x0)
    s.close()
