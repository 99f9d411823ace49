"""The LQR beyond the paper: its design, and its goal on scenario 2 with the motors in the loop.

Goal: scenario 2 settles (q6, q7 within 1 % of their peak) in <= 5 s, every motor force
<= 20 N with the commanded wrench always realizable (no saturation), and no more eq 34 energy
than the paper's composite controller in the same set-up (20 s, the actuator FMU's exact
allocation, eq 9 clamped at 12.96 N as that FMU does).
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import GainError, LqrController, build_controller, design_lqr
from controllers.actuation import wrench_margin, wrench_polytope
from controllers.model import NominalModel
from controllers.presets import TABLE_I
from fmus.plant.twin import PlantTwin
from slungload.analysis.prediction import simulate_zoh

from .loop import Allocator, loop_eigenvalues, settling_time

ENVELOPE = [np.r_[q, np.zeros(7)] for q in TABLE_I.values()]


@pytest.fixture(scope="module")
def model():
    return NominalModel()


@pytest.fixture(scope="module")
def plant():
    return PlantTwin(backend="c")


@pytest.mark.parametrize("alpha", [0.3, 0.8, 1.2])
def test_prescribed_degree_of_stability(model, alpha):
    """Re(s) < -alpha; near the least-effort limit (large rho) the 12 swing poles sit at
    -2 alpha (the yaw pair, a double integrator weighted by Q_extra, a little further left)."""
    d = design_lqr(model, alpha=alpha, rho=1e6)
    re = np.sort(d.eigenvalues.real)
    assert re.max() < -alpha
    np.testing.assert_allclose(re[2:], -2 * alpha, atol=1e-3)
    assert re[0] < -2 * alpha


def test_input_weight_is_raised_to_respect_the_motors(model):
    d = design_lqr(model, alpha=0.8, rho=1e-2, envelope=ENVELOPE, margin=0.9)
    assert d.rho > 1e-2 and d.usage <= 0.9 and d.usage == pytest.approx(0.9, abs=0.01)
    d0 = design_lqr(model, alpha=0.8, rho=1e-2)  # no envelope: as asked
    assert d0.rho == 1e-2


def test_unreachable_decay_is_refused(model):
    with pytest.raises(GainError, match="no input weight keeps the envelope"):
        design_lqr(model, alpha=2.0, envelope=ENVELOPE)


def test_linearized_closed_loop_matches_the_design(plant):
    ctrl = build_controller("lqr")
    eig = loop_eigenvalues(plant, ctrl)
    assert eig.real.max() == pytest.approx(-1.6, abs=1e-3)
    assert ctrl.design.usage < 0.4 and ctrl.design.ellipsoid_usage > 1.0  # certificate: loose


def test_settings_are_checked_all_at_once():
    with pytest.raises(GainError) as info:
        LqrController(gains={"alpha": -1, "beta": 2}, envelope=[np.zeros(5)], reference=[0.0])
    for part in ("unknown LQR setting 'beta'", "alpha must be", "reference", "envelope"):
        assert part in str(info.value)


def test_scenario_1_settles_within_5s_with_realizable_wrench(plant):
    ctrl = build_controller("lqr")
    run = simulate_zoh(plant, ctrl, TABLE_I["scenario-1"], T=8.0)
    H, h = wrench_polytope()
    assert min(wrench_margin(u, H, h) for u in run.u_cmd) > 0
    assert settling_time(run, 5) <= 5.0
    assert settling_time(run, 6) <= 5.0


@pytest.fixture(scope="module")
def scenario_2_runs(plant, alloc_lib):
    """LQR and the paper's CA (FL, V.B gains) on scenario 2, 20 s, motors in the loop."""
    q0 = TABLE_I["scenario-2"]
    lqr = simulate_zoh(plant, build_controller("lqr"), q0, T=20.0, actuator=Allocator(alloc_lib))
    ca = simulate_zoh(plant, build_controller("sim-fl"), q0, T=20.0, actuator=Allocator(alloc_lib))
    return lqr, ca


@pytest.mark.slow
def test_lqr_meets_its_goal_on_scenario_2(scenario_2_runs):
    run, _ = scenario_2_runs
    t6, t7 = settling_time(run, 5), settling_time(run, 6)
    assert t6 <= 5.0 and t7 <= 5.0
    assert (t6, t7) == pytest.approx((3.84, 3.89), abs=0.05)  # measured
    assert run.F.max() <= 20.0 and run.F.min() >= 0.0
    assert run.F.max() == pytest.approx(6.65, abs=0.05)  # measured
    np.testing.assert_allclose(run.u, run.u_cmd, atol=1e-6)  # never saturated
    assert np.abs(run.X[-1, :7]).max() < 1e-4


@pytest.mark.slow
def test_lqr_uses_less_energy_than_the_composite_controller(scenario_2_runs):
    lqr, ca = scenario_2_runs
    assert lqr.energy < ca.energy
    assert lqr.energy == pytest.approx(19580, rel=0.01)  # measured
    assert ca.energy == pytest.approx(30552, rel=0.01)  # paper: 31560
    assert ca.F.max() == pytest.approx(20.0)  # CA saturates


def test_c_backend_equals_numpy_at_random_states_and_references(model):
    rng = np.random.default_rng(20261216)
    ref = rng.uniform(-0.1, 0.1, 7)
    c = LqrController(model=model, gains={"alpha": 0.8}, reference=ref)
    py = LqrController(model=model, gains={"alpha": 0.8}, reference=ref, backend="python")
    assert c.backend == "c" and py.backend == "python"
    worst = 0.0
    for _ in range(200):
        q, qd = rng.uniform(-0.6, 0.6, 7), rng.uniform(-2.0, 2.0, 7)
        u_c, u_py = c(0.0, q, qd), py(0.0, q, qd)
        assert np.abs(u_py).max() > 0.1
        worst = max(worst, float(np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py)))))
    assert worst <= 1e-12, worst
    with pytest.raises(GainError, match="backend must be one of"):
        LqrController(model=model, backend="fortran")
