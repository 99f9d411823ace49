"""Controllers linearized through their interface, closed by interconnect, dominant mode."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import build_controller
from slungload.analysis import exact_linearization
from slungload.analysis.closed_loop import (
    Z_NAMES,
    close_loop,
    closed_loop_eigenvalues,
    dominant,
    linearize_controller,
    set_integral,
)

LAWS = [
    ("sim-fl", "composite"),
    ("sim-fl", "superposition"),
    ("sim-pd", "composite"),
    ("sim-pd", "superposition"),
    ("sim-pd-integral", "composite"),
    ("lqr", None),
]


def _nonlinear_closed_loop_matrix(twin, ctrl, eps=1e-6):
    """d/dx [qd; qdd(q, qd, ctrl(q, qd))] at rest by central differences (stateless laws)."""
    A = np.zeros((14, 14))

    def f(x):
        return np.concatenate([x[7:], twin.forward_dynamics(x[:7], x[7:], ctrl(0.0, x[:7], x[7:]))])

    for j in range(14):
        d = np.zeros(14)
        d[j] = eps
        A[:, j] = (f(d) - f(-d)) / (2 * eps)
    return A


@pytest.mark.parametrize("preset,law", [x for x in LAWS if x[0] != "sim-pd-integral"], ids=lambda v: str(v))
def test_interconnected_loop_is_the_nonlinear_loop_linearized(twin, preset, law):
    ctrl = build_controller(preset, law=law)
    cl = close_loop(exact_linearization(twin), linearize_controller(ctrl))
    A = _nonlinear_closed_loop_matrix(twin, ctrl)
    assert np.max(np.abs(cl.A - A)) / np.max(np.abs(A)) < 1e-7
    assert cl.output_labels == [f"q[{i}]" for i in range(1, 8)] + [f"qd[{i}]" for i in range(1, 8)]


def test_closed_loop_figures_of_the_controllers_readme(twin):
    """The controllers' own figures (their README): max Re -0.337 CA-FL, -0.332 SA-FL,
    -0.382 CA-PD, -0.383 SA-PD; LQR below -alpha = -0.8."""
    P = exact_linearization(twin)
    got = {}
    for preset, law in LAWS:
        cl = close_loop(P, linearize_controller(build_controller(preset, law=law)))
        got[(preset, law)] = closed_loop_eigenvalues(cl).real.max()
    assert got[("sim-fl", "composite")] == pytest.approx(-0.3367, abs=1e-4)
    assert got[("sim-fl", "superposition")] == pytest.approx(-0.3323, abs=1e-4)
    assert got[("sim-pd", "composite")] == pytest.approx(-0.3819, abs=1e-4)
    assert got[("sim-pd", "superposition")] == pytest.approx(-0.3828, abs=1e-4)
    assert got[("sim-pd-integral", "composite")] == pytest.approx(-0.261, abs=1e-3)
    assert got[("lqr", None)] < -0.8


def test_integral_action_adds_three_states(twin):
    ctrl = build_controller("sim-pd-integral")
    K = linearize_controller(ctrl)
    assert K.state_labels == list(Z_NAMES)
    np.testing.assert_allclose(K.A, 0.0)
    np.testing.assert_allclose(K.B[:, :3], -np.eye(3))  # dz/dt = q_d,s - q_s
    np.testing.assert_allclose(K.B[:, 3:], 0.0)
    assert np.abs(K.C).max() > 0
    np.testing.assert_array_equal(ctrl.integral, 0.0)  # the law is left reset
    cl = close_loop(exact_linearization(twin), K)
    assert cl.nstates == 17 and cl.state_labels[-3:] == [f"controller_{z}" for z in Z_NAMES]


def test_set_integral_checks_the_law_integrates_eq_36():
    class Odd:
        stateful = True
        reference = np.zeros(7)
        integral = np.ones(3)

        def reset(self):
            pass

        def step(self, t, q, qd, dt):
            return np.zeros(3)

    with pytest.raises(TypeError, match="eq 36"):
        set_integral(Odd(), [0.1, 0.0, 0.0])


def test_dominant_pair_and_settling_time(twin):
    """CA-FL at rest: the load swings (x and y, multiplicity 2) dominate at -0.337 +- 2.685j;
    the 1 % settling time ln(100)/0.337 = 13.7 s is what the controllers measure (13.1 s,
    S2 CA-FL response time of q6, q7). The 1 kHz zero-order hold moves it by < 1e-9."""
    cl = close_loop(exact_linearization(twin), linearize_controller(build_controller("sim-fl")))
    d = dominant(cl)
    assert d.eigenvalue == pytest.approx(complex(-0.33672, 2.68490), abs=1e-5)
    assert d.multiplicity == 2
    assert d.settling_1pct_s == pytest.approx(np.log(100) / 0.33672, rel=1e-4)
    assert d.zeta == pytest.approx(0.1244, abs=1e-4)
    assert abs(dominant(cl, sample_time=1e-3).eigenvalue - d.eigenvalue) < 1e-9


def test_motor_lag_is_a_first_order_lag_per_channel(twin):
    P = exact_linearization(twin)
    K = linearize_controller(build_controller("sim-fl"))
    fast = close_loop(P, K, tau_motor=1e-5)
    assert fast.nstates == 17
    nominal = dominant(close_loop(P, K)).eigenvalue
    assert dominant(fast).eigenvalue == pytest.approx(nominal, abs=1e-5)
    slow = closed_loop_eigenvalues(close_loop(P, K, tau_motor=0.05))
    assert slow.real.max() > dominant(close_loop(P, K)).sigma  # a lag costs damping somewhere
