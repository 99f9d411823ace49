"""The plant's mechanical port: F_suspension (the force on the crane) and the velocity-driven suspension point."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

from fmus.plant.twin import PlantTwin
from tests.fmus.plant.fmu_driver import Slave
from tests.reference.pinocchio_plant import PinocchioPlant

SEED = 20_260_023
SWING = [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]  # the test_plant_fmu scenario-2 start


def q_start(values):
    return {f"q_start[{i + 1}]": v for i, v in enumerate(values)}


def vec(base, values):
    return {f"{base}[{i + 1}]": float(v) for i, v in enumerate(values)}


@pytest.fixture(scope="module")
def twin(fmus):  # after the session's build (the twin library lives in the same folder)
    return PlantTwin(backend="c")


# ----------------------------------------------------------------------------- the force
@pytest.mark.parametrize("mode", [0, 1])
def test_at_rest_the_cable_pulls_the_crane_down_with_the_whole_weight(fmus, twin, mode):
    """(0, 0, -m_total g) to rounding (1e-13 N; measured: equal to the last bit), at the start and after
    steps; in velocity mode also for a suspension point moving at a constant velocity (an inertial frame)."""
    start = {"suspension_input": mode, **vec("v_suspension", (0.4, -0.3, 0.2))}
    s = Slave(fmus["plant"], start)
    s.initialize()
    forces = [s.array("F_suspension", 3)]
    for i in range(3):
        s.step(100, t0=i * 0.1)
        forces.append(s.array("F_suspension", 3))
    q = s.array("q", 7)
    s.close()
    weight = np.array([0.0, 0.0, -twin.m_total * twin.g])
    assert weight[2] == pytest.approx(-6.03 * 9.81, rel=1e-15)  # every mass: 0.15 + 0.32 + 0.1 + 0 + 4.06 + 1.4 kg
    np.testing.assert_allclose(np.array(forces), np.tile(weight, (4, 1)), rtol=0, atol=1e-13)
    assert np.abs(q).max() == 0.0


SWING_CASES = {
    "free": {},
    "thrust_wind": {
        "F_x": 3.0,
        "F_y": -2.0,
        "tau_z": 0.02,
        **vec("F_wind_platform", (1.5, -0.8, 0.6)),
        **vec("F_wind_load", (0.5, 0.7, -0.3)),
        **vec("a_suspension", (0.6, -0.4, 0.9)),
    },
}


@pytest.mark.parametrize("case", list(SWING_CASES))
def test_force_matches_pinocchio_rnea_along_5s_swings(fmus, case):
    """Every 10 ms of a 5 s swing (1 ms steps) F_suspension equals the independent reference: Pinocchio's
    RNEA reaction at the suspension joint at the FMU's state, with ABA's qdd, gravity g_eff and the
    thrust, torque and wind as external forces. Relative error (norm) <= 1e-12 (the issue asks 1e-9);
    measured 1.1e-15 in both cases, with |F - weight| up to 11 N (free) and 18 N (thrust and wind)."""
    inputs = SWING_CASES[case]
    ref = PinocchioPlant()
    s = Slave(fmus["plant"], q_start(SWING))
    s.initialize()
    s.set(inputs)
    u = [inputs.get(n, 0.0) for n in ("F_x", "F_y", "tau_z")]
    ins = {
        b: [inputs.get(f"{b}[{i}]", 0.0) for i in (1, 2, 3)] for b in ("F_wind_platform", "F_wind_load", "a_suspension")
    }
    worst = 0.0
    for k in range(500):
        s.step(10, t0=k * 1e-2)
        q, qd, force = s.array("q", 7), s.array("qd", 7), s.array("F_suspension", 3)
        want = ref.suspension_force(q, qd, u, ins["F_wind_platform"], ins["F_wind_load"], ins["a_suspension"])
        worst = max(worst, np.linalg.norm(force - want) / np.linalg.norm(want))
    swing = np.abs(s.array("q", 7)).max()
    s.close()
    assert swing > 0.05  # it did swing
    assert worst <= 1e-12, worst


def test_twin_force_is_the_fmus(fmus, twin):
    """The twin evaluates the same generated function: the FMU's output equals it to rounding (1e-13 N,
    measured 0), at the FMU's state with the accelerations of the inputs held over the last step."""
    inputs = SWING_CASES["thrust_wind"]
    s = Slave(fmus["plant"], q_start(SWING))
    s.initialize()
    s.set(inputs)
    s.step(700)
    q, qd, force = s.array("q", 7), s.array("qd", 7), s.array("F_suspension", 3)
    s.close()
    u = [inputs[n] for n in ("F_x", "F_y", "tau_z")]
    ins = [[inputs[f"{b}[{i}]"] for i in (1, 2, 3)] for b in ("F_wind_platform", "F_wind_load", "a_suspension")]
    qdd = twin.forward_dynamics(q, qd, u, *ins)
    np.testing.assert_allclose(force, twin.suspension_force(q, qd, qdd, u, *ins), rtol=0, atol=1e-13)


# ------------------------------------------------------------------ the velocity input
_A = np.array([0.8, 0.5, 0.3])  # m/s2: a(t) = A sin(w t), v(t) = A (1 - cos(w t)) / w, from rest
_W = 2.0


def _drive(path, mode, h, t_end=5.0, at_end=False):
    """q after every step of a run driven by a(t) (mode 0) or v(t) (mode 1), sampled at the step's start
    (as a master holds an input over a step), or with ``at_end`` v at the step's end."""
    s = Slave(path, {"suspension_input": mode})
    s.initialize()
    out = []
    for k in range(int(round(t_end / h))):
        t = k * h
        if mode == 0:
            s.set(vec("a_suspension", _A * np.sin(_W * t)))
        else:
            t_v = t + h if at_end else t
            s.set(vec("v_suspension", _A * (1.0 - np.cos(_W * t_v)) / _W))
        s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        out.append(s.array("q", 7))
    s.close()
    return np.array(out)


@pytest.fixture(scope="module")
def exact_swing():
    """q every 1 ms of the same motion with a(t) continuous (Pinocchio, DOP853 at rtol 1e-12)."""
    accel = lambda t: _A * np.sin(_W * t)  # noqa: E731
    _, q, _ = PinocchioPlant().simulate(np.zeros(7), np.zeros(7), 5.0, 1e-3, a_suspension=accel)
    return q


def test_velocity_driven_converges_to_acceleration_driven_at_first_order(fmus, exact_swing):
    """The same smooth motion given as a velocity and as an acceleration, each held over the step from its
    value at the step's start, 5 s, h = 4, 2, 1 ms (max |q| 0.34 rad). Measured max |q_v - q_a|:
    1.637e-3, 8.193e-4, 4.098e-4 rad, order 0.999 and 0.999; against the exact motion the acceleration
    run errs 4.099e-4 and the velocity run 8.197e-4 at 1 ms (its acceleration lags by h, the held
    acceleration's by h/2), both order 1.000. Given the velocity at the step's end (a master that steps
    the crane first, or iterates) the velocity run is second order: 2.161e-6, 5.401e-7, 1.350e-7 rad."""
    diff, err_v, err_end = [], [], []
    for h in (4e-3, 2e-3, 1e-3):
        stride = int(round(h / 1e-3))
        exact = exact_swing[stride::stride]
        q_a, q_v = _drive(fmus["plant"], 0, h), _drive(fmus["plant"], 1, h)
        q_end = _drive(fmus["plant"], 1, h, at_end=True)
        diff.append(np.abs(q_v - q_a).max())
        err_v.append(np.abs(q_v - exact).max())
        err_end.append(np.abs(q_end - exact).max())
    order = np.log2(np.array(diff[:-1]) / np.array(diff[1:]))
    order_v = np.log2(np.array(err_v[:-1]) / np.array(err_v[1:]))
    order_end = np.log2(np.array(err_end[:-1]) / np.array(err_end[1:]))
    assert np.all((0.98 < order) & (order < 1.02)), (diff, order)
    assert np.all((0.98 < order_v) & (order_v < 1.02)), (err_v, order_v)
    assert np.all((1.98 < order_end) & (order_end < 2.02)), (err_end, order_end)
    assert 4.0e-4 < diff[-1] < 4.2e-4 and err_end[-1] < 1.4e-7


def test_velocity_reached_is_the_velocity_given(fmus):
    """A velocity ramp (0 -> 0.5 m/s along x over 1 s, then constant) and the acceleration it implies
    (0.5 m/s2 over [h, 1 s + h]: the velocity at t_k is reached at t_k + h) give the same motion: q within
    1e-14 rad (measured 8e-17 of 0.087; the derived acceleration differs from 0.5 by rounding)."""
    h, n = 1e-3, 2000
    runs = []
    for mode in (1, 0):
        s = Slave(fmus["plant"], {"suspension_input": mode})
        s.initialize()
        qs = []
        for k in range(n):
            if mode == 1:
                s.set({"v_suspension[1]": 0.5 * min(k * h, 1.0)})
            else:
                s.set({"a_suspension[1]": 0.5 if 1 <= k <= 1000 else 0.0})
            s.fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            qs.append(s.array("q", 7))
        s.close()
        runs.append(np.array(qs))
    assert np.abs(runs[0]).max() > 0.01  # the ramp swung the platform
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-14)


def test_fmu_state_holds_the_suspension_velocity(fmus):
    """getFMUstate/setFMUstate restore the suspension point's velocity v_s with the joints: after a
    detour with another velocity, the restored instance repeats the first run bit for bit."""
    s = Slave(fmus["plant"], {"suspension_input": 1, **q_start(SWING)})
    s.initialize()
    s.set({"v_suspension[2]": 0.3})
    s.step(50)
    state = s.fmu.getFMUstate()

    def run(v):
        s.set({"v_suspension[2]": v})
        s.step(50, t0=0.05)
        return np.concatenate([s.array("q", 7), s.array("F_suspension", 3)])

    first = run(0.6)
    s.fmu.setFMUstate(state)
    run(-1.0)  # a detour: v_s becomes -1.0
    s.fmu.setFMUstate(state)
    again = run(0.6)
    s.fmu.freeFMUstate(state)
    s.close()
    assert np.array_equal(first, again)


@pytest.mark.parametrize("fmi", [2, 3])
def test_simulate_fmu_velocity_driven(fmus, fmus3, twin, fmi):
    """fmpy's simulate_fmu drives plant.fmu (FMI 2.0 and 3.0) by a velocity ramp: the weight at the start,
    a swing after, and the same numbers from both builds."""
    path = {2: fmus, 3: fmus3}[fmi]["plant"]
    signal = np.array([(0.0, 0.0), (1.0, 0.5), (2.0, 0.5)], dtype=[("time", float), ("v_suspension[1]", float)])
    res = simulate_fmu(
        str(path),
        stop_time=2.0,
        step_size=1e-3,
        output_interval=1e-3,
        start_values={"suspension_input": 1},
        input=signal,
        output=["q[2]", "F_suspension[1]", "F_suspension[3]"],
    )
    assert res["F_suspension[3]"][0] == pytest.approx(-twin.m_total * twin.g, rel=1e-15)
    assert np.abs(res["q[2]"]).max() > 0.01
    # while the point accelerates forward (+x) the load lags: the cable pulls the crane back (-x)
    assert res["F_suspension[1]"][500] < -1.0
    if fmi == 3:
        other = simulate_fmu(
            str(fmus["plant"]),
            stop_time=2.0,
            step_size=1e-3,
            output_interval=1e-3,
            start_values={"suspension_input": 1},
            input=signal,
            output=["q[2]", "F_suspension[1]", "F_suspension[3]"],
        )
        for name in ("q[2]", "F_suspension[1]", "F_suspension[3]"):
            assert np.array_equal(res[name], other[name])


# ------------------------------------------------------------------------ energy audit
_H, _SEG, _NSEG = 1e-3, 2000, 10  # 10 segments of 2 s of constant suspension-point acceleration


def _simpson(y, h):
    return h / 3 * (y[0] + y[-1] + 4 * y[1:-1:2].sum() + 2 * y[2:-1:2].sum())


@pytest.mark.parametrize("mode", [0, 1])
def test_work_at_the_port_is_the_inertial_energy_change(fmus, twin, mode):
    """Uncontrolled, undamped plant, 20 s, under a suspension point moving with a seeded piecewise-constant
    acceleration (10 segments of 2 s, 1 ms steps; given as a_suspension, or as the velocity at each step's
    end). The work the support does on the hanging system, W = -int F_suspension . v_s dt (Simpson's rule
    over each segment, the segment's first sample the force just after its switch, from the twin at the
    FMU's state), equals the change of the inertial-frame mechanical energy (PlantTwin.inertial_energy)
    at every segment's end: |W - dE| <= 1e-6 max|W| (measured 4.3e-13 of 322 J) and <= 1e-9 of the swing's
    own energy change (suspension-point frame, max 2.2 J; measured 6.2e-11); both modes alike."""
    accel = np.random.default_rng(SEED).normal(0.0, 0.5, (_NSEG, 3))
    s = Slave(fmus["plant"], {"suspension_input": mode, **q_start(SWING), **vec("a_suspension", accel[0])})
    s.initialize()
    v, z, work = np.zeros(3), 0.0, 0.0
    q, qd = s.array("q", 7), s.array("qd", 7)
    e0, swing0 = twin.inertial_energy(q, qd, v, z), twin.energy(q, qd)
    errors, works, swings = [], [], []
    for j, a in enumerate(accel):
        force = [twin.suspension_force(q, qd, twin.forward_dynamics(q, qd, a_suspension=a), a_suspension=a)]
        speeds = [v]
        for k in range(_SEG):
            v_end = v + a * ((k + 1) * _H)
            s.set(vec("a_suspension", a) if mode == 0 else vec("v_suspension", v_end))
            s.fmu.doStep(currentCommunicationPoint=(j * _SEG + k) * _H, communicationStepSize=_H)
            force.append(s.array("F_suspension", 3))
            speeds.append(v_end)
        work += _simpson(-np.einsum("ij,ij->i", np.array(force), np.array(speeds)), _H)
        z += v[2] * _SEG * _H + 0.5 * a[2] * (_SEG * _H) ** 2
        v = v + a * (_SEG * _H)
        q, qd = s.array("q", 7), s.array("qd", 7)
        errors.append(work - (twin.inertial_energy(q, qd, v, z) - e0))
        works.append(work)
        swings.append(twin.energy(q, qd) - swing0)
    s.close()
    err = np.abs(errors).max()
    assert err <= 1e-6 * np.abs(works).max(), (err, np.abs(works).max())
    assert err <= 1e-9 * np.abs(swings).max(), (err, np.abs(swings).max())
