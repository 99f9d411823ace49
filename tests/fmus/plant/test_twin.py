"""The plant twin: C and Python backends agree, rest is an equilibrium, modes match theory."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.plant.generated import plant_model as gen
from fmus.plant.twin import PlantParams, PlantTwin, mode_frequencies

RNG_SEED = 20261214


@pytest.fixture(scope="module")
def twins():
    return PlantTwin(backend="c"), PlantTwin(backend="python")


def _states(n=20):
    rng = np.random.default_rng(RNG_SEED)
    return [(rng.uniform(-1.2, 1.2, 7), rng.uniform(-3, 3, 7), rng.uniform(-2, 2, 3)) for _ in range(n)]


@pytest.mark.parametrize("state", _states(), ids=lambda s: f"q1={s[0][0]:.3f}")
def test_c_and_python_backends_agree(twins, state):
    """Same generated expressions, two backends: rtol 1e-12 on every quantity."""
    tc, tp = twins
    q, qd, a = state
    for x, y in zip(tc.dynamics_terms(q, qd, a), tp.dynamics_terms(q, qd, a)):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=0)
    kc, kp = tc.kinematics(q, qd), tp.kinematics(q, qd)
    for key in kc:
        np.testing.assert_allclose(kc[key], kp[key], rtol=1e-12, atol=1e-15)
    qdd = tp.forward_dynamics(q, qd, [3.0, -2.0, 0.5], [1.0, 2.0, 0.0], [0.0, -1.0, 0.5], a)
    np.testing.assert_allclose(
        tc.forward_dynamics(q, qd, [3.0, -2.0, 0.5], [1.0, 2.0, 0.0], [0.0, -1.0, 0.5], a), qdd, rtol=1e-10, atol=1e-12
    )  # C Cholesky vs LAPACK LU: rounding of a 7x7 solve
    np.testing.assert_allclose(tc.load_imu_acc(q, qd, qdd, a), tp.load_imu_acc(q, qd, qdd, a), rtol=1e-12, atol=1e-15)
    assert tc.energy(q, qd) == pytest.approx(tp.energy(q, qd), rel=1e-12)


def test_mass_matrix_symmetric_positive_definite(twins):
    tc, _ = twins
    for q, _, _ in _states():
        M = tc.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 0


def test_rest_is_an_equilibrium_to_machine_precision(twins):
    """q = 0, qd = 0, zero input: the accelerations are exactly zero."""
    for tw in twins:
        qdd = tw.forward_dynamics(np.zeros(7), np.zeros(7))
        assert np.abs(qdd).max() <= 1e-15


def test_linearized_modes_match_exact_eigen_analysis():
    """Eigenvalues of the finite-difference linearization of the nonlinear twin at q = 0
    equal the frequencies of K v = w^2 M v with M, K differentiated exactly (sympy)."""
    tw = PlantTwin(backend="c")
    M0, K0 = (np.array(x).reshape(7, 7) for x in gen.rest_modes(tw.p, [tw.g]))
    exact = mode_frequencies(M0, K0)
    A, _ = tw.linearize()
    lin = np.sort(np.abs(np.linalg.eigvals(A).imag))[::2]
    np.testing.assert_allclose(lin, exact, rtol=1e-7, atol=1e-6)
    # Pendulum structure: a yaw mode with no restoring force and three pairs of swing modes.
    assert exact[0] == pytest.approx(0.0, abs=1e-9)
    assert exact[1] == pytest.approx(exact[2], rel=1e-12)


def test_single_pendulum_limit():
    """Textbook limit: every mass but the platform's vanishes, so the swing about x (q1, q4)
    is a point mass on two massless links.  Its slow mode is the simple pendulum of length
    L1 + L2, w = sqrt(g / (L1 + L2)); the other mode's frequency grows without bound as the
    hook mass goes to zero."""
    p = PlantParams(
        m_cable1=1e-9,
        m_cable2=1e-9,
        m_cable3=1e-9,
        m_hook=1e-9,
        m_platform=1.0,
        I_platform=(1e-9, 1e-9, 1e-9),
        m_load=1e-9,
        L1=1.0,
        L2=0.5,
    )
    tw = PlantTwin(p, backend="c")
    M0, K0 = (np.array(x).reshape(7, 7) for x in gen.rest_modes(tw.p, [tw.g]))
    w = mode_frequencies(M0[[0, 3]][:, [0, 3]], K0[[0, 3]][:, [0, 3]])
    assert w[0] == pytest.approx(np.sqrt(9.81 / 1.5), rel=1e-6)
    assert w[1] > 1e3


def test_params_from_mapping_names():
    p = PlantParams.from_mapping({"I_platform[2]": 0.5, "m_load": 3.0, "d_joint": [1] * 7})
    assert p.I_platform == (0.0646, 0.5, 0.0682) and p.m_load == 3.0 and p.d_joint == (1.0,) * 7
    with pytest.raises(KeyError, match="unknown plant parameter 'mass'"):
        PlantParams.from_mapping({"mass": 1.0})


def test_twin_does_not_import_sympy():
    """The twin is on the controllers' start-up path: it must not pull in sympy."""
    import subprocess
    import sys

    code = "import sys, fmus.plant.twin; print('sympy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
