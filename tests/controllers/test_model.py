"""The nominal model's C terms equal numpy transcriptions on the pure-Python twin."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.model import NominalModel
from controllers.osc import task_jacobian
from fmus.plant.twin import PlantParams

from .reference import eq3, python_twin, task

SEED = 20261215
CRANE = PlantParams(L1=3.7, L2=0.45, m_load=22.0, m_hook=10.0)


def _states(n=12):
    rng = np.random.default_rng(SEED)
    return [(rng.uniform(-0.6, 0.6, 7), rng.uniform(-2.0, 2.0, 7)) for _ in range(n)]


@pytest.fixture(scope="module", params=[None, CRANE], ids=["paper", "crane"])
def models(request):
    return NominalModel(request.param), python_twin(request.param)


@pytest.mark.parametrize("state", _states(), ids=lambda s: f"q1={s[0][0]:+.3f}")
def test_eq3_terms(models, state):
    model, tw = models
    q, qd = state
    lam, gr, J = model.eq3_at(q, qd)
    gam, rho, lam_ref, J_ref = eq3(tw, q, qd)
    np.testing.assert_allclose(lam, lam_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(gr, gam + rho, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(J, J_ref, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("state", _states(4), ids=lambda s: f"q1={s[0][0]:+.3f}")
def test_evaluator_freezes_joints_at_fill(models, state):
    model, _ = models
    q, qd = state
    keep = np.array([[1, 1, 1, 0, 0, 0, 0], [1, 1, 1, 0, 0, 1, 1], [1] * 7])
    fill = np.array([0.0, 0.0, 0.0, 0.01, -0.02, 0.03, 0.04])
    lam, gr, J = model.evaluator(keep, fill * (1 - keep))(q, qd)
    for k in range(3):
        qk = np.where(keep[k] == 1, q, fill)
        qdk = np.where(keep[k] == 1, qd, 0.0)
        ref = model.eq3_at(qk, qdk)
        np.testing.assert_array_equal(lam[k], ref.lam)
        np.testing.assert_array_equal(gr[k], ref.gr)
        np.testing.assert_array_equal(J[k], ref.J)


@pytest.mark.parametrize("state", _states(6), ids=lambda s: f"q1={s[0][0]:+.3f}")
def test_task_coordinates_and_jacobian(models, state):
    """x_o = [x, y, psi] of eq 21, J_o exact vs central differences."""
    model, tw = models
    q, _ = state
    x_o, J_o = model.task_at(q)
    x_ref, J_ref = task(tw, q)
    np.testing.assert_allclose(x_o, x_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(J_o, J_ref, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("state", _states(6), ids=lambda s: f"q1={s[0][0]:+.3f}")
def test_osc_terms(models, state):
    """Jbar_o = (J M^-1 J_t^T (J_t M^-1 J_t^T)^-1)[:, :3]; the rest as eq 3 and the task."""
    model, tw = models
    q, qd = state
    out = model.osc_at(q, qd)
    Mq, _, J, _, _ = tw.dynamics_terms(q, qd)
    x_ref, J_o = task(tw, q)
    J_t = task_jacobian(J_o)
    Mi = np.linalg.inv(Mq)
    Jbar_t = J @ Mi @ J_t.T @ np.linalg.inv(J_t @ Mi @ J_t.T)
    np.testing.assert_allclose(out.Jbar_o, Jbar_t[:, :3], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(out.x_o, x_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(out.xd_o, J_o @ qd, rtol=1e-6, atol=1e-8)
    gam, rho, lam, _ = eq3(tw, q, qd)
    np.testing.assert_allclose(out.lam, lam, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(out.gr, gam + rho, rtol=1e-9, atol=1e-9)


def test_fast_path_returns_views_overwritten_by_the_next_call():
    model = NominalModel()
    ev = model.evaluator(np.ones((1, 7)))
    lam1 = ev(np.full(7, 0.1), np.zeros(7))[0]
    first = lam1.copy()
    lam2 = ev(np.full(7, -0.2), np.zeros(7))[0]
    assert lam1 is lam2 and not np.array_equal(first, lam2)
