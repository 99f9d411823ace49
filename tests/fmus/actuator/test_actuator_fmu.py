"""The actuator FMUs: conformance, equality with the C solver, failures, lag, eq 34, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmus.actuator import alloc_ctypes as alloc_lib_module
from fmus.actuator import contract as act
from tests.fmus.plant.fmu_driver import Slave

KINDS = ("planar6", "omni8")
N_MOTOR = {"planar6": 6, "omni8": 8}
CONTRACTS = {"planar6": act.PLANAR6, "omni8": act.OMNI8}
H = 1e-3


def fmu(fmus, kind):
    return fmus[f"actuator_{kind}"]


def full_wrench(kind, u_cmd):
    """The allocator's wrench vector: omni8 holds F_z, tau_x, tau_y at zero."""
    if kind == "planar6":
        return np.asarray(u_cmd, dtype=float)
    return np.array([u_cmd[0], u_cmd[1], 0.0, 0.0, 0.0, u_cmd[2]])


def ok_values(ok):
    return {f"motor_ok[{i + 1}]": bool(v) for i, v in enumerate(ok)}


def cmd_values(u):
    return {f"u_cmd[{j + 1}]": float(v) for j, v in enumerate(u)}


class Run:
    """Step an actuator FMU, recording every output after every step."""

    def __init__(self, slave, n_motor):
        self.s, self.n = slave, n_motor
        self.k = 0
        self.rows = {key: [] for key in ("F", "omega", "u", "saturated", "span_lost", "clamped", "E", "t")}

    def step(self, u_cmd=None, ok=None):
        if u_cmd is not None:
            self.s.set(cmd_values(u_cmd))
        if ok is not None:
            self.s.set(ok_values(ok))
        self.s.step(1, h=H, t0=self.k * H)
        self.k += 1
        r = self.rows
        r["t"].append(self.k * H)
        r["F"].append(self.s.array("F_motor", self.n))
        r["omega"].append(self.s.array("omega_motor", self.n))
        r["u"].append(self.s.array("u", 3))
        r["E"].append(self.s.get("E_metric")[0])
        sat, span, cl = self.s.flags("saturated", "span_lost", "omega_clamped")
        r["saturated"].append(sat)
        r["span_lost"].append(span)
        r["clamped"].append(cl)

    def __getitem__(self, key):
        return np.array(self.rows[key])


def messages(slave, text):
    return [m for _, _, m in slave.messages if text in m]


# ------------------------------------------------------------------ conformance
@pytest.mark.parametrize("kind", KINDS)
def test_validates(kind, fmus):
    assert validate_fmu(str(fmu(fmus, kind))) == []


@pytest.mark.parametrize("kind", KINDS)
def test_simulate_fmu_standalone(kind, fmus):
    res = simulate_fmu(
        str(fmu(fmus, kind)),
        stop_time=0.5,
        output_interval=H,
        start_values={"u_cmd[1]": 3.0, "u_cmd[2]": -1.0, "u_cmd[3]": 0.4, "tau_motor": 0.02},
        output=["u[1]", "u[2]", "u[3]", "F_motor[1]", "E_metric", "saturated"],
    )
    assert len(res) == 501
    # settled at t = 0 on the start command (initialization state), and stays there
    np.testing.assert_allclose([res["u[1]"][-1], res["u[2]"][-1], res["u[3]"][-1]], [3.0, -1.0, 0.4], atol=1e-12)
    assert not res["saturated"].any() and res["E_metric"][-1] > 0


@pytest.mark.parametrize("kind", KINDS)
def test_default_parameters_are_the_solvers(kind, alloc_lib):
    """The contract's A and weights are the allocator's built-in planar6 / omni8 set-up."""
    cfg = getattr(alloc_lib, kind)()
    starts = {v.name: v.starts() for v in CONTRACTS[kind].variables}
    np.testing.assert_array_equal(np.reshape(starts["A"], cfg.matrix.shape), cfg.matrix)
    rows = (0, 1, 2) if kind == "planar6" else (0, 1, 5)
    np.testing.assert_array_equal(starts["w_fallback"], cfg.weights[list(rows)])
    if kind == "omni8":
        np.testing.assert_array_equal(starts["w_held"], cfg.weights[[2, 3, 4]])
    assert starts["F_max"] == [cfg.F_max]


# ------------------------------------------------------------------ equality with the solver
def random_commands(rng, kind, n):
    """Attainable and saturating commands of the paper's magnitudes (F_max = 20 N)."""
    scale = rng.choice([0.5, 3.0, 15.0, 60.0], size=(n, 1))
    return rng.normal(size=(n, 3)) * [1.0, 1.0, 0.4] * scale


@pytest.mark.parametrize("warm", (True, False))
@pytest.mark.parametrize("mode", (0, 1))
@pytest.mark.parametrize("kind", KINDS)
def test_fmu_equals_solver_called_directly(kind, mode, warm, fmus, alloc_lib):
    """Seeded random commands and failure masks: F_motor, u, saturated and span_lost of the FMU
    equal alloc_solve_warm (warm_start true, with the FMU's sequence of warm states from a cold
    start at initialization) or alloc_solve (warm_start false) and alloc_span_ok through ctypes
    (F bit for bit; u to 1e-12 N, the FMU sums A F itself), and the cold alloc_solve to 1e-12 N
    in both cases."""
    rng = np.random.default_rng(20250 + 10 * mode + len(kind))
    n = N_MOTOR[kind]
    cfg = getattr(alloc_lib, kind)(20.0, mode)
    rows = [0, 1, 2] if kind == "planar6" else [0, 1, 5]
    s = Slave(fmu(fmus, kind), {"mode": mode, "warm_start": warm})
    s.initialize()
    run = Run(s, n)
    U = random_commands(rng, kind, 300)
    ok = np.ones(n, dtype=int)
    state = np.full(n, alloc_lib_module.STATE_UNKNOWN, dtype=np.int32)
    assert alloc_lib.solve_warm(cfg, np.zeros(cfg.n_wrench), state)[0] == 0  # initialization
    for k, u in enumerate(U):
        if k % 25 == 0:
            ok = np.ones(n, dtype=int)
            ok[rng.choice(n, int(rng.integers(0, 3)), replace=False)] = 0
        run.step(u, ok)
        if warm:
            rc, F, u_real, sat, _ = alloc_lib.solve_warm(cfg, full_wrench(kind, u), state, ok)
        else:
            rc, F, u_real, sat, _ = alloc_lib.solve(cfg, full_wrench(kind, u), ok)
        assert rc == 0
        np.testing.assert_array_equal(run["F"][-1], F)
        rc, F_cold, _, sat_cold, _ = alloc_lib.solve(cfg, full_wrench(kind, u), ok)
        assert rc == 0 and sat_cold == sat
        np.testing.assert_allclose(F, F_cold, rtol=0, atol=1e-12)
        np.testing.assert_allclose(run["u"][-1], u_real[rows], rtol=0, atol=1e-12)
        assert run["saturated"][-1] == bool(sat)
        assert run["span_lost"][-1] == (alloc_lib.span_ok(cfg, ok) == 0)
    s.close()
    assert run["saturated"].any() and not run["saturated"].all()


# ------------------------------------------------------------------ rotor failures (Fig 12)
def fig12_command(t):
    """A stabilization-like wrench (damped swing of a few newtons, small yaw torque)."""
    decay = math.exp(-t / 1.5)
    return [6.0 * decay * math.sin(2.4 * t), 4.0 * decay * math.cos(2.4 * t + 0.3), 0.3 * decay * math.sin(4.6 * t)]


def run_failure(fmus, failed, steps=4000, t_fail=2.0, kind="planar6", log=None):
    s = Slave(fmu(fmus, kind), log=log)
    s.initialize()
    run = Run(s, N_MOTOR[kind])
    ok = np.ones(N_MOTOR[kind], dtype=int)
    for k in range(steps):
        if k == round(t_fail / H):
            ok[[m - 1 for m in failed]] = 0
            run.step(fig12_command(k * H), ok)
        else:
            run.step(fig12_command(k * H))
    s.close()
    return s, run


def test_fig12_motors_2_and_6_fail_and_the_rest_redistribute(fmus):
    s, run = run_failure(fmus, (2, 6))
    _, nominal = run_failure(fmus, ())
    after = run["t"] > 2.0 + 1e-12
    F = run["F"]
    U = np.array([fig12_command(k * H) for k in range(len(F))])
    # the full commanded wrench stays attainable: realized = commanded, never saturated
    np.testing.assert_allclose(run["u"], U, rtol=0, atol=1e-9)
    assert not run["saturated"].any() and not run["span_lost"].any()
    # motors 2 and 6 give nothing from the failure on; the others take over their share
    assert np.all(F[after][:, [1, 5]] == 0.0) and np.all(F[~after][:, [1, 5]].max(axis=0) > 1)
    assert np.all((F >= 0.0) & (F <= 20.0))
    gain = F[after][:, [0, 2, 3, 4]].sum(axis=1) - nominal["F"][after][:, [0, 2, 3, 4]].sum(axis=1)
    assert gain.mean() > 0.5
    np.testing.assert_array_equal(nominal["F"][~after], F[~after])
    changed = messages(s, "motor_ok changed")
    assert changed == [
        "t = 2: motor_ok changed: failed motor(s) 2, 6; the working motors still span the commanded wrench space"
    ]


def test_motors_1_and_2_lose_the_span_and_log_it_once(fmus):
    """Motors 3-6 each push -0.5 N along x per newton, so every wrench they make has F_x < 0:
    +F_x is lost, and so are pure +-F_y and +-tau_z (F_x = 0); only -F_x is left."""
    s, run = run_failure(fmus, (1, 2))
    after = run["t"] > 2.0 + 1e-12
    assert not run["span_lost"][~after].any() and run["span_lost"][after].all()
    lost = messages(s, "span lost")
    assert len(lost) == 1 and len(messages(s, "span_lost")) == 1
    assert lost[0].startswith("t = 2: span lost: with motor(s) 1, 2 failed")
    assert "(unattainable alone: +F_x, +F_y, -F_y, +tau_z, -tau_z)" in lost[0]
    # a positive F_x command cannot be met: saturated, and the realized F_x is <= 0
    pos = after & (np.array([fig12_command(t - H)[0] for t in run["t"]]) > 0.1)
    assert run["saturated"][pos].all() and (run["u"][pos, 0] <= 1e-12).all()


def test_span_regained_is_logged_once(fmus):
    s = Slave(fmu(fmus, "planar6"))
    s.initialize()
    run = Run(s, 6)
    run.step([1.0, 0, 0], [0, 0, 1, 1, 1, 1])
    run.step()
    run.step(None, [1] * 6)
    run.step()
    s.close()
    assert list(run["span_lost"]) == [True, True, False, False]
    assert len(messages(s, "span lost")) == 1
    assert messages(s, "span regained") == ["t = 0.002: span regained: failed motor(s) none; span_lost = false"]


def test_omni8_any_single_failure_loses_the_span(fmus):
    """With F_z, tau_x, tau_y held at zero, A_o spans the commanded space only with all 8."""
    s = Slave(fmu(fmus, "omni8"), ok_values([1, 1, 1, 0, 1, 1, 1, 1]))
    s.initialize()
    assert s.flags("span_lost")[0]
    assert len(messages(s, "at initialization: span lost: with motor(s) 4 failed")) == 1
    s.close()


def test_omni8_parasitic_wrench_is_negligible(fmus):
    rng = np.random.default_rng(7)
    s = Slave(fmu(fmus, "omni8"))
    s.initialize()
    worst = 0.0
    for k, u in enumerate(random_commands(rng, "omni8", 200)):
        s.set(cmd_values(u))
        s.step(1, h=H, t0=k * H)
        held = s.array("u_held", 3)
        if not s.flags("saturated")[0]:
            assert np.abs(held).max() < 1e-9
        worst = max(worst, np.abs(held).max() / max(1.0, np.abs(u).max()))
    s.close()
    assert worst < 1e-3


# ------------------------------------------------------------------ eq 34
@pytest.mark.parametrize("tau", (0.0, 0.03))
@pytest.mark.parametrize("kind", KINDS)
def test_energy_metric_is_eq34_of_the_logged_outputs(kind, tau, fmus):
    """E_metric = sum over communication steps of h * sum_i F_motor_i omega_motor_i, with the
    values the FMU outputs at the end of each step (rtol 1e-12: only summation order)."""
    rng = np.random.default_rng(34)
    s = Slave(fmu(fmus, kind), {"tau_motor": tau})
    s.initialize()
    run = Run(s, N_MOTOR[kind])
    for u in random_commands(rng, kind, 400):
        run.step(u)
    s.close()
    per_step = H * np.sum(run["F"] * run["omega"], axis=1)
    np.testing.assert_allclose(run["E"], np.cumsum(per_step), rtol=1e-12)
    assert run["E"][-1] > 0


# ------------------------------------------------------------------ eq 9 range
def test_thrust_above_f_peak_is_clamped_and_flagged(fmus, alloc_lib):
    s = Slave(fmu(fmus, "planar6"))
    s.initialize()
    peak = alloc_lib.poly_peak(act.POLY_PAPER)
    assert len(messages(s, "F_max = 20 N is above F_peak = 12.9597 N")) == 1
    run = Run(s, 6)
    run.step([30.0, 0.0, 0.0])  # motors 1 and 2 at 15 N each
    run.step([5.0, 0.0, 0.0])
    run.step([30.0, 0.0, 0.0])
    s.close()
    assert list(run["clamped"]) == [True, False, True]
    F, omega = run["F"][0], run["omega"][0]
    assert F[0] == pytest.approx(15.0) and omega[0] == alloc_lib.omega(act.POLY_PAPER, peak)[0]
    assert omega[0] == pytest.approx(1633.09, abs=0.01)
    assert (
        len(
            messages(
                s, "is above F_peak = 12.9597 N, the top of eq 9's valid range [0, F_peak]: omega_motor is clamped"
            )
        )
        == 1
    )


# ------------------------------------------------------------------ motor lag
def test_motor_lag_reaches_63_percent_at_tau(fmus, alloc_lib):
    """First-order lag, integrated exactly for the held set-point: after a command step at
    t = 0 every thrust is F_sp (1 - exp(-t / tau)) at every communication point, to 1e-12
    relative (rounding only); at t = tau that is 63.2 %."""
    tau = 0.05
    u = [4.0, 1.0, 0.2]
    s = Slave(fmu(fmus, "planar6"), {"tau_motor": tau})
    s.initialize()
    run = Run(s, 6)
    for _ in range(200):
        run.step(u)
    s.close()
    _, F_sp, _, _, _ = alloc_lib.solve(alloc_lib.planar6(), u)
    t = run["t"][:, None]
    np.testing.assert_allclose(run["F"], F_sp * (1.0 - np.exp(-t / tau)), rtol=1e-12, atol=1e-14)
    at_tau = run["F"][round(tau / H) - 1]
    active = F_sp > 0.0
    assert active.sum() >= 3
    np.testing.assert_allclose(at_tau[active] / F_sp[active], 1.0 - math.exp(-1.0), rtol=1e-12)
    assert 1.0 - math.exp(-1.0) == pytest.approx(0.632, abs=5e-4)
    np.testing.assert_allclose(run["u"][round(tau / H) - 1], np.multiply(u, 0.6321205588285577), rtol=1e-12)


def test_failed_motor_stops_at_once_under_lag(fmus):
    s = Slave(fmu(fmus, "planar6"), {"tau_motor": 0.05, **cmd_values([4.0, 0.0, 0.0])})
    s.initialize()
    run = Run(s, 6)
    run.step(None, [0, 1, 1, 1, 1, 1])
    s.close()
    assert run["F"][0][0] == 0.0 and run["F"][0][1] > 0.0


# ------------------------------------------------------------------ bad parameters
@pytest.mark.parametrize(
    "name, value, expected",
    [
        ("F_max", 0.0, "F_max = 0 must be greater than 0"),
        ("F_max", -3.0, "F_max = -3 must be greater than 0"),
        ("A[2,3]", float("nan"), "A[2,3] = nan is not a finite number"),
        ("mode", 2, "mode = 2 is outside [0, 1]"),
        ("tau_motor", -0.1, "tau_motor = -0.10000000000000001 is outside [0, inf]"),
        ("w_fallback[3]", 0.0, "w_fallback[3] = 0 must be greater than 0"),
    ],
)
@pytest.mark.parametrize("kind", KINDS)
def test_bad_parameter_is_refused_with_its_name(kind, name, value, expected, fmus):
    s = Slave(fmu(fmus, kind))
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.assert_set_refused({name: value}, expected)


def test_polynomial_without_an_increasing_range_is_refused(fmus):
    s = Slave(fmu(fmus, "planar6"), {"poly[4]": -1.0})
    with pytest.raises(FMICallException):
        s.initialize()
    assert messages(s, "poly[4] = -1: eq 9 must increase at F = 0"), s.messages
    s.fmu.freeInstance()


def test_tunable_f_max_and_mode_change_mid_run(fmus):
    s = Slave(fmu(fmus, "planar6"))
    s.initialize()
    run = Run(s, 6)
    run.step([30.0, 0.0, 0.0])
    s.set({"F_max": 9.0, "mode": 1})
    run.step()
    with pytest.raises(FMICallException):
        s.set({"F_max": -1.0})
    s.fmu.freeInstance()
    assert run["F"][0].max() == pytest.approx(15.0) and run["F"][1].max() == 9.0
    assert run["saturated"][1]


# ------------------------------------------------------------------ FMU state
def test_fmu_state_restore_reproduces_bit_for_bit(fmus):
    rng = np.random.default_rng(3)
    U = random_commands(rng, "omni8", 60)
    s = Slave(fmu(fmus, "omni8"), {"tau_motor": 0.02})
    s.initialize()
    run = Run(s, 8)
    for u in U[:30]:
        run.step(u)
    state = s.fmu.getFMUstate()
    for u in U[30:]:
        run.step(u, [1, 1, 0, 1, 1, 1, 1, 1])
    first = run["F"][-1], run["E"][-1]
    s.fmu.setFMUstate(state)
    run.k = 30
    for u in U[30:]:
        run.step(u, [1, 1, 0, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(run["F"][-1], first[0])
    assert run["E"][-1] == first[1]
    assert len(messages(s, "span lost")) == 2  # once per pass through the failure
    s.fmu.freeFMUstate(state)
    s.close()
