"""Equilibria: zero, constant wind, and the non-zero equilibrium of Section V.C."""

from __future__ import annotations

import numpy as np
import pytest

from slungload.analysis import find_equilibrium, holding_inputs, static_residual

from .conftest import Q_VC


def test_rest_is_the_equilibrium_of_zero_inputs(twin):
    """Every yaw is an equilibrium (q3 has no restoring force); the other joints hang at 0."""
    op = find_equilibrium(twin, q_guess=[0.01, -0.02, 0.0, 0.01, 0.0, 0.02, -0.01])
    np.testing.assert_allclose(np.delete(op.q, 2), 0.0, atol=1e-10)
    assert op.residual < 1e-12
    assert any("q[3]" in n for n in op.notes), "the yaw has no restoring force"


def test_wind_on_the_platform_leaves_the_load_hanging_vertically(points, twin):
    """Wind on the platform only: cables 1 and 2 lean downwind, the load cable stays vertical
    (no horizontal force below the platform): q2 + q5 + q7 = 0 and q1 + q4 + q6 = 0."""
    op = points["wind"]
    assert op.residual < 1e-10
    assert op.q[1] < -0.05 and op.q[0] > 0.05  # +x wind: q2 < 0; +y wind: q1 > 0
    kin = twin.kinematics(op.q, np.zeros(7))
    d = kin["p_load"] - kin["p_platform"]
    assert np.hypot(d[0], d[1]) < 1e-9


def test_vc_configuration_is_held_by_a_wrench_only_approximately(points, twin):
    """q = [0, 0.19, 0, 0, 0.01, 0, -0.20] is not an exact equilibrium of our model for any
    wrench: the best F_x = -11.10 N leaves 0.017 and 0.034 N m on q2 and q5; the exact
    equilibrium under that wrench is within 0.0021 rad of it (q2 0.1912, q5 0.0080, q7 -0.1992)."""
    held, r = holding_inputs(twin, Q_VC)
    assert held.u[0] == pytest.approx(-11.102, abs=1e-3)
    assert abs(held.u[1]) < 1e-9 and abs(held.u[2]) < 1e-9
    assert 0.01 < np.abs(r).max() < 0.05
    vc = points["vc"]
    assert vc.residual < 1e-10
    assert np.abs(vc.q - Q_VC).max() < 2.5e-3
    np.testing.assert_allclose(static_residual(twin, vc.q, vc.u), 0.0, atol=1e-10)


def test_vc_configuration_is_our_equilibrium_to_the_printed_digits(points):
    """The paper prints two decimals; the exact equilibrium under F_x = -11.10 N rounds to them."""
    np.testing.assert_array_equal(np.round(points["vc"].q, 2) + 0.0, Q_VC)


def test_vc_configuration_is_exact_with_an_upward_force_on_the_platform(twin):
    """With a fourth input it is exact: F_x = -8.83 N and 11.69 N upward on the platform (as if
    the load were 1.19 kg lighter) hold it to rounding."""
    held, r = holding_inputs(twin, Q_VC, free=("F_x", "F_y", "tau_z", "F_wind_platform[3]"))
    assert np.abs(r).max() < 1e-10
    assert held.u[0] == pytest.approx(-8.826, abs=1e-3)
    assert held.F_wind_platform[2] == pytest.approx(11.688, abs=1e-3)
