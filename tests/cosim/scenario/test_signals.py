"""Signal blocks (cosim.scenario.signals): derivative, integrator, low-pass against their exact discrete responses."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.master import Master
from cosim.scenario.signals import make_block
from cosim.system import System

H = 0.01


def _run(kind: str, options: dict, signal, n: int = 2000, size: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The block ``kind`` driven by ``signal(t)`` in a master at the step H: times and outputs."""
    src = FunctionBlock("src", H, {}, {"x": size}, lambda t, u: {"x": signal(t)})
    blk = make_block(kind, "blk", H, {"size": size, **options})
    r = Master(System([src, blk], [("src.x", "blk.u")]), H).run(n_steps=n)
    return r.time, r["blk.y"].reshape(r.time.size, -1)


def _steady(G: complex, w: float, t: np.ndarray) -> np.ndarray:
    """The steady response of a discrete transfer function of gain ``G`` at ``e^{j w H}`` to ``sin(w t)``."""
    return abs(G) * np.sin(w * t + np.angle(G))


def test_the_derivative_of_a_ramp_is_exact_after_its_transient():
    """y_k = c (1 - a^k): the filter's exact response to the held backward difference (3e-14
    measured; bounded at 1e-12 relative)."""
    tau, c = 0.05, 1.7
    t, y = _run("derivative", {"tau": tau}, lambda t: c * t, n=1000)
    a = np.exp(-H / tau)
    k = np.rint(t / H)
    np.testing.assert_allclose(y[:, 0], c * (1.0 - a**k), rtol=1e-12, atol=1e-14)
    assert y[-1, 0] == pytest.approx(c, rel=1e-13)  # a^1000 = 2e-87: the ramp's slope exactly


def test_the_unfiltered_derivative_is_the_backward_difference():
    t, y = _run("derivative", {}, lambda t: np.sin(3.0 * t), n=100)
    np.testing.assert_allclose(y[1:, 0], np.diff(np.sin(3.0 * t)) / H, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("w", [1.0, 10.0, 60.0])
def test_the_derivative_of_a_sine_has_the_discrete_gain_and_phase(w):
    """After 20 s (a^2000 < 1e-86) the output is the steady response of
    (1 - a)(1 - z^-1) / (H (1 - a z^-1)); measured agreement 2e-13 of the gain (1e-11 bound)."""
    tau = 0.02
    a = np.exp(-H / tau)
    z = np.exp(1j * w * H)
    G = (1 - a) * (1 - 1 / z) / (H * (1 - a / z))
    t, y = _run("derivative", {"tau": tau}, lambda t: np.sin(w * t))
    tail = slice(-200, None)
    np.testing.assert_allclose(y[tail, 0], _steady(G, w, t[tail]), atol=1e-11 * abs(G))


def test_the_trapezoid_integrator_is_exact_for_a_ramp():
    """y = y0 + c t^2 / 2 for u = c t (rounding only: 1e-15 measured, 1e-12 bound)."""
    c = 2.5
    t, y = _run("integrator", {"initial": 0.4}, lambda t: c * t, n=500)
    np.testing.assert_allclose(y[:, 0], 0.4 + 0.5 * c * t**2, rtol=1e-12)


def test_the_euler_integrator_sums_the_held_inputs():
    """y_k = H sum_{j<k} u_j = c H^2 k (k - 1) / 2 for u = c t."""
    c = 2.5
    t, y = _run("integrator", {"method": "euler"}, lambda t: c * t, n=500)
    k = np.rint(t / H)
    np.testing.assert_allclose(y[:, 0], c * H**2 * k * (k - 1) / 2, rtol=1e-12, atol=1e-15)


def test_the_integrator_of_a_sine_has_the_discrete_gain_and_phase():
    """Trapezoid: (H/2)(1 + z^-1) / (1 - z^-1) at e^{jwH}, about the constant the start leaves."""
    w = 5.0
    z = np.exp(1j * w * H)
    G = (H / 2) * (1 + 1 / z) / (1 - 1 / z)
    t, y = _run("integrator", {}, lambda t: np.sin(w * t), n=1000)
    ss = _steady(G, w, t)
    offset = y[:, 0] - ss  # the integral of a sine from 0 is the steady response plus a constant
    assert np.ptp(offset) < 1e-12


def test_the_lowpass_step_response_is_the_exact_zoh_discretization():
    """u = 1 from t = H on: y_k = 1 - a^(k-1), the filter's exact state for the held input."""
    tau = 0.1
    t, y = _run("lowpass", {"tau": tau}, lambda t: 1.0 if t > 0.5 * H else 0.0, n=300)
    a = np.exp(-H / tau)
    k = np.rint(t / H)
    np.testing.assert_allclose(y[:, 0], np.where(k >= 1, 1.0 - a ** np.maximum(k - 1, 0), 0.0), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("w", [0.5, 10.0, 100.0])
def test_the_lowpass_of_a_sine_has_the_discrete_gain_and_phase(w):
    """(1 - a) z^-1 / (1 - a z^-1) at e^{jwH} after the transient (a^1800 ~ 1e-78); measured 1e-13."""
    tau = 0.025
    a = np.exp(-H / tau)
    z = np.exp(1j * w * H)
    G = (1 - a) / z / (1 - a / z)
    t, y = _run("lowpass", {"tau": tau, "initial": 0.0}, lambda t: np.sin(w * t))
    tail = slice(-200, None)
    np.testing.assert_allclose(y[tail, 0], _steady(G, w, t[tail]), atol=1e-12)


def test_vector_blocks_treat_each_element_alone():
    """A 3-element derivative equals three 1-element ones, bit for bit."""

    def sig(t):
        return [t, np.sin(t), t * t]

    _, y3 = _run("derivative", {"tau": 0.03}, sig, n=200, size=3)
    for i in range(3):
        _, y1 = _run("derivative", {"tau": 0.03}, lambda t, i=i: sig(t)[i], n=200)
        assert np.array_equal(y3[:, i], y1[:, 0])


@pytest.mark.parametrize(
    "kind, options, message",
    [
        ("derivative", {"tau": -1.0}, "tau must be a finite number >= 0"),
        ("lowpass", {"tau": float("nan")}, "tau must be a finite number >= 0"),
        ("integrator", {"method": "rk4"}, "method must be 'trapezoid' or 'euler'"),
        ("integrator", {"size": 0}, "size must be >= 1"),
        ("lowpass", {"gain": 2.0}, "unexpected keyword argument 'gain'"),
    ],
)
def test_bad_options_are_refused_by_name(kind, options, message):
    with pytest.raises(errors.ScenarioError, match=message):
        make_block(kind, "b", H, options)
