"""The exact linearization: against the generated rest modes, and against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import eigh

from fmus.plant.generated.plant_model import rest_modes
from fmus.plant.twin import PlantTwin
from slungload.analysis import (
    ALL_INPUTS,
    STATE_NAMES,
    WRENCH,
    OperatingPoint,
    exact_linearization,
    exact_matrices,
)

from .conftest import rel_diff


@pytest.mark.parametrize(
    "params",
    [{}, {"L1": 5.0, "m_hook": 2.0}, {"L3": 2.0, "m_load": 14.0}],
    ids=["default", "crane-like", "long-heavy-load"],
)
def test_rest_frequencies_match_rest_modes(params):
    """At q = 0 the eigenvalues of A are +-j omega, omega^2 the generalized eigenvalues of
    (K0, M0) from the sympy-differentiated ``rest_modes``: same to 1e-12 relative (the yaw's
    omega^2 = 0 to 1e-12 of the largest)."""
    tw = PlantTwin(params)
    M0, K0 = (np.reshape(a, (7, 7)) for a in rest_modes(tw.p, [tw.g]))
    w2 = eigh(K0, M0, eigvals_only=True)
    lam = np.linalg.eigvals(exact_linearization(tw).A)
    got = np.sort(np.abs(lam.imag))[::2]
    np.testing.assert_allclose(got**2, np.sort(w2), rtol=1e-12, atol=1e-12 * w2.max())
    np.testing.assert_allclose(lam.real, 0.0, atol=1e-9)


def test_names_are_the_fmu_variable_names(twin):
    sys = exact_linearization(twin, inputs=ALL_INPUTS)
    assert sys.state_labels == list(STATE_NAMES) == sys.output_labels
    assert sys.input_labels == list(ALL_INPUTS)
    assert exact_linearization(twin).input_labels == list(WRENCH)


@pytest.mark.parametrize("name", ["rest", "wind", "vc"])
def test_exact_agrees_with_central_differences_of_the_twin(points, twin, name):
    """Independent check of every column (wind and suspension inputs too): central differences
    of the twin's forward dynamics, step 1e-5, agree to 1e-8 relative."""
    op = points[name]
    A, B = exact_matrices(twin, op)
    q0, z = op.q, np.zeros(7)
    base = np.concatenate([op.u, op.F_wind_platform, op.F_wind_load, op.a_suspension])

    def qdd(q, qd, v):
        return twin.forward_dynamics(q, qd, v[0:3], v[3:6], v[6:9], v[9:12])

    e = 1e-5
    Afd = np.zeros((14, 14))
    Afd[:7, 7:] = np.eye(7)
    for j in range(7):
        d = np.zeros(7)
        d[j] = e
        Afd[7:, j] = (qdd(q0 + d, z, base) - qdd(q0 - d, z, base)) / (2 * e)
        Afd[7:, 7 + j] = (qdd(q0, d, base) - qdd(q0, -d, base)) / (2 * e)
    Bfd = np.zeros((14, 12))
    for j in range(12):
        d = np.zeros(12)
        d[j] = e
        Bfd[7:, j] = (qdd(q0, z, base + d) - qdd(q0, z, base - d)) / (2 * e)
    assert rel_diff(Afd, A) < 1e-8
    assert rel_diff(Bfd, B) < 1e-8


def test_joint_damping_enters_the_velocity_block():
    tw = PlantTwin({"d_joint": (0.5,) * 7})
    A, _ = exact_matrices(tw, OperatingPoint.rest())
    expected = -np.linalg.solve(tw.mass_matrix(np.zeros(7)), 0.5 * np.eye(7))
    np.testing.assert_allclose(A[7:, 7:], expected, rtol=1e-12)


def test_refuses_a_point_that_is_not_an_equilibrium(twin):
    with pytest.raises(ValueError, match="not an equilibrium"):
        exact_matrices(twin, OperatingPoint(np.array([0.1, 0, 0, 0, 0, 0, 0])))
