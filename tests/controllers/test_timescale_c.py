"""The compiled three-time-scale laws (backend "c") against the Python reference (backend "python")."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import CompositeController, GainError, SuperpositionController, preset_gains

SEED = 20261216
LAWS = {"composite": CompositeController, "superposition": SuperpositionController}
CASES = [(a, s) for a in LAWS for s in ("fl", "pd")]
IDS = [f"{a[:2].upper()}-{s}" for a, s in CASES]
TOL = 1e-12  # |u_c - u_py| <= TOL * max(1, |u_py|), every component


def _random_setup(rng, slow):
    """Random nominal parameters, gains (full matrices near the presets), reference."""
    nominal = {
        "L1": rng.uniform(0.5, 1.2),
        "L2": rng.uniform(0.5, 1.2),
        "L3": rng.uniform(0.4, 1.0),
        "m_platform": rng.uniform(3.0, 6.0),
        "m_load": rng.uniform(0.5, 3.0),
        "m_hook": rng.uniform(0.0, 0.5),
    }
    base = preset_gains("sim-pd" if slow == "pd" else "sim-fl")
    gains = {}
    for name, diag in base.items():
        d = np.asarray(diag, dtype=float)
        n = d.size
        gains[name] = np.diag(d * rng.uniform(0.5, 2.0, n)) + 0.1 * d.mean() * rng.uniform(-1, 1, (n, n))
    ref = np.r_[rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.05, 0.05, 4)]
    return nominal, gains, ref


def _close(u_c, u_py):
    scale = np.maximum(1.0, np.abs(u_py))
    return np.max(np.abs(u_c - u_py) / scale)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_c_law_equals_python_at_random_states_gains_references_and_models(case):
    approach, slow = case
    rng = np.random.default_rng(SEED)
    worst, n = 0.0, 0
    for _ in range(8):  # 8 random controllers ...
        nominal, gains, ref = _random_setup(rng, slow)
        kw = dict(params=nominal, gains=gains, slow=slow, reference=ref)
        c = LAWS[approach](backend="c", **kw)
        py = LAWS[approach](backend="python", model=c.model, **{k: v for k, v in kw.items() if k != "params"})
        for _ in range(25):  # ... at 25 random states each
            q, qd = rng.uniform(-0.6, 0.6, 7), rng.uniform(-2.0, 2.0, 7)
            u_c, u_py = c(0.0, q, qd), py(0.0, q, qd)
            assert np.all(np.isfinite(u_py)) and np.abs(u_py).max() > 1.0
            worst = max(worst, _close(u_c, u_py))
            n += 1
    assert n == 200 and worst <= TOL, worst


@pytest.mark.parametrize("anti_windup", ["conditional", "back-calculation", "none"])
@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_c_integral_action_and_anti_windup_follow_python(case, anti_windup):
    """A sequence of steps with saturated and unsaturated actuators: u and the integrator agree."""
    approach, slow = case
    rng = np.random.default_rng(SEED + 1)
    nominal, gains, ref = _random_setup(rng, slow)
    gains["K_is"] = np.diag(rng.uniform(50.0, 500.0, 3)) + rng.uniform(-5, 5, (3, 3))
    kw = dict(gains=gains, slow=slow, reference=ref, anti_windup=anti_windup, tracking_time=0.05)
    c = LAWS[approach](params=nominal, backend="c", **kw)
    py = LAWS[approach](model=c.model, backend="python", **kw)
    assert c.stateful and py.stateful
    moved = 0
    for k in range(60):
        q, qd = rng.uniform(-0.5, 0.5, 7), rng.uniform(-1.0, 1.0, 7)
        u_c, u_py = c.step(0.01 * k, q, qd, 0.01), py.step(0.01 * k, q, qd, 0.01)
        assert _close(u_c, u_py) <= TOL
        np.testing.assert_allclose(c.integral, py.integral, rtol=1e-12, atol=1e-15)
        sat = [True, False, None][k % 3]  # the flag, or inferred from the wrench
        u_real = u_py * (0.5 if k % 2 else 1.0)  # odd steps: half the wrench realized
        before = py.integral
        c.applied(u_real, sat)
        py.applied(u_real, sat)
        moved += not np.array_equal(before, py.integral)
        np.testing.assert_allclose(c.integral, py.integral, rtol=1e-12, atol=1e-15)
    # the anti-windup did act (except "none") on some of the 60 steps
    assert (moved > 5) if anti_windup != "none" else moved == 0
    c.reset()
    assert not c.integral.any()


def test_default_backend_is_c_and_python_is_selectable():
    g = preset_gains("sim-fl")
    assert CompositeController(gains=g).backend == "c"
    assert SuperpositionController(gains=g, backend="python").backend == "python"
    with pytest.raises(GainError, match="backend must be one of"):
        CompositeController(gains=g, backend="fortran")


def test_c_law_reports_a_mass_matrix_that_is_not_positive_definite():
    # a negative load mass makes the nominal mass matrix indefinite: both backends refuse it
    g = preset_gains("sim-fl")
    for backend in ("c", "python"):
        ctrl = CompositeController(params={"m_load": 1.4}, gains=g, backend=backend)
        ctrl.model._p[11] = -50.0
        with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
            ctrl(0.0, np.full(7, 0.1), np.zeros(7))
