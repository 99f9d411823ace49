"""Operational-space control: eqs 21-25 transcribed, the nullspace decoupling of eqs 22-24,
closed-loop eigenvalues on the crane."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import OperationalSpaceController, preset_gains
from controllers.model import NominalModel
from controllers.osc import nullspace_jacobian, task_jacobian, transformed_dynamics
from fmus.plant.twin import PlantParams, PlantTwin

from .loop import loop_eigenvalues
from .reference import osc_law, python_twin

SEED = 20261217
#: The crane of VI.B; the paper gives neither the hook mass nor L3: ours, 10 kg and 0.75 m.
CRANE = PlantParams(L1=3.7, L2=0.45, L3=0.75, m_load=22.0, m_hook=10.0)


def _states(n=6):
    rng = np.random.default_rng(SEED)
    return [(rng.uniform(-0.4, 0.4, 7), rng.uniform(-1.0, 1.0, 7)) for _ in range(n)]


@pytest.fixture(scope="module", params=[PlantParams(), CRANE], ids=["paper", "crane"])
def params(request):
    return request.param


@pytest.mark.parametrize("state", _states(), ids=lambda s: f"q1={s[0][0]:+.3f}")
def test_law_equals_numpy_transcription(params, state):
    q, qd = state
    gains = preset_gains("crane-osc")
    ctrl = OperationalSpaceController(params, gains)
    np.testing.assert_allclose(ctrl(0.0, q, qd), osc_law(python_twin(params), q, qd, gains), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("state", _states(4), ids=lambda s: f"q1={s[0][0]:+.3f}")
def test_nullspace_coordinates_decouple_the_inertia(params, state):
    """Eq 24: with v_n = N qd, Mbar = T^-T M T^-1 has no task-nullspace blocks; J_t T^-1 = [I 0]."""
    q, qd = state
    model = NominalModel(params)
    td = transformed_dynamics(model, q, qd)
    Mbar, T = td["Mbar"], td["T"]
    scale = np.abs(Mbar).max()
    assert np.abs(Mbar[:5, 5:]).max() < 1e-10 * scale
    assert np.abs(Mbar[5:, :5]).max() < 1e-10 * scale
    np.testing.assert_allclose(td["J_t"] @ np.linalg.inv(T), np.eye(7)[:5], atol=1e-10)
    np.testing.assert_allclose(td["Jbar_o"], model.osc_at(q, qd).Jbar_o, rtol=1e-9, atol=1e-10)


def test_jbar_o_does_not_depend_on_the_nullspace_basis(params):
    q, qd = _states(1)[0]
    model = NominalModel(params)
    Mq, _, J, _, _ = model.twin.dynamics_terms(q, qd)
    J_t = task_jacobian(model.task_at(q)[1])
    Z = np.linalg.svd(J_t)[2][5:]
    mix = np.random.default_rng(SEED).normal(size=(2, 2))
    for Zb in (Z, mix @ Z):
        N = np.linalg.solve(Zb @ Mq @ Zb.T, Zb @ Mq)
        Jbar = J @ np.linalg.inv(np.vstack([J_t, N]))
        np.testing.assert_allclose(Jbar[:, :3], model.osc_at(q, qd).Jbar_o, rtol=1e-9, atol=1e-10)
    N = nullspace_jacobian(Mq, J_t)
    np.testing.assert_allclose(N @ Z.T @ np.linalg.inv(N @ Z.T), np.eye(2), atol=1e-12)
    np.testing.assert_allclose(N @ np.linalg.solve(Mq, J_t.T), 0.0, atol=1e-10)  # N M^-1 J_t^T = 0


@pytest.mark.parametrize("m_hook", [0.0, 10.0, 50.0])
@pytest.mark.xfail(
    strict=True,
    reason="the crane gains of VI.B (K_pl = 2, K_dl = 0.002) do not "
    "stabilize our crane model at rest for any hook mass we tried (max Re +0.93, "
    "+1.09, +0.85 for 0, 10, 50 kg): the load term cancels the load's gravity "
    "stiffness and puts back almost none",
)
def test_crane_preset_closed_loop_is_stable(m_hook):
    params = PlantParams(L1=3.7, L2=0.45, L3=0.75, m_load=22.0, m_hook=m_hook)
    ctrl = OperationalSpaceController(params, preset_gains("crane-osc"))
    assert loop_eigenvalues(PlantTwin(params), ctrl).real.max() < 0


def test_osc_stabilizes_the_crane_with_stiffer_load_gains():
    """The same law with K_pl = 200, K_dl = 20 (ours) is stable on the crane (10 kg hook)."""
    gains = {**preset_gains("crane-osc"), "K_pl": [200.0, 200.0], "K_dl": [20.0, 20.0]}
    ctrl = OperationalSpaceController(CRANE, gains)
    eig = loop_eigenvalues(PlantTwin(CRANE), ctrl)
    assert eig.real.max() == pytest.approx(-0.099, abs=2e-3)


def test_task_reference_moves_the_equilibrium():
    """With x_o^d = [0.1, 0, 0] the task PD pushes the platform towards +x (world)."""
    ctrl = OperationalSpaceController(
        CRANE, {**preset_gains("crane-osc"), "K_pl": [0, 0], "K_dl": [0, 0]}, reference=[0.1, 0.0, 0.0]
    )
    u = ctrl(0.0, np.zeros(7), np.zeros(7))
    # at rest the load term is zero and the platform's body x is the world x
    assert u[0] > 0 and abs(u[1]) < 1e-9 and abs(u[2]) < 1e-9


def test_c_backend_equals_python_at_random_states_gains_references_and_models():
    rng = np.random.default_rng(20261216)
    worst, n = 0.0, 0
    base = preset_gains("crane-osc")
    for _ in range(8):
        nominal = {
            "L1": rng.uniform(0.5, 4.0),
            "L2": rng.uniform(0.3, 1.0),
            "L3": rng.uniform(0.4, 1.0),
            "m_load": rng.uniform(0.5, 25.0),
        }
        gains = {}
        for name, diag in base.items():
            d = np.asarray(diag, dtype=float)
            gains[name] = np.diag(d * rng.uniform(0.5, 2.0, d.size)) + 0.1 * d.mean() * rng.uniform(
                -1, 1, (d.size, d.size)
            )
        ref = rng.uniform(-0.3, 0.3, 3)
        c = OperationalSpaceController(nominal, gains, reference=ref)
        py = OperationalSpaceController(gains=gains, reference=ref, model=c.model, backend="python")
        assert c.backend == "c"
        for _ in range(25):
            q, qd = rng.uniform(-0.5, 0.5, 7), rng.uniform(-1.5, 1.5, 7)
            u_c, u_py = c(0.0, q, qd), py(0.0, q, qd)
            assert np.abs(u_py).max() > 0.1
            worst = max(worst, float(np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py)))))
            n += 1
    assert n == 200 and worst <= 1e-12, worst
