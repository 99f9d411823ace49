"""Prediction meets simulation: the dominant mode's decay rate, linear model vs nonlinear run.

The nonlinear run is the plant twin integrated by RK4 at ``dt`` with the control law sampled and
held over each step (ZOH), as the co-simulation does at 1 kHz, from a small initial state (by
default scenario 2 scaled to 1 %).  Two measurements of the decay rate ``-sigma``:

``modal``
    the dominant cluster's modal coordinates ``eta = W^H x`` (``W``: left eigenvectors of the
    linear closed loop for the dominant eigenvalue and its conjugate, ``x`` the run's state, with
    the integrator for a law with integral action).  For the linear loop ``|eta(t)| =
    |eta(0)| exp(sigma t)`` exactly, every other mode projected out; the slope of ``log |eta|``
    fitted over the run is the measured rate.
``envelope``
    model-free: the slope of the log of the peaks of ``|q(t)|`` (one per period of the dominant
    pair) over the second half of the run, where the dominant mode is all that is left.
"""

from __future__ import annotations

import numpy as np

from .closed_loop import close_loop, dominant, linearize_controller
from .exact import exact_linearization
from .names import N_Q

__all__ = ["simulate_zoh", "modal_decay_rate", "envelope_decay_rate", "predict_and_measure"]


def simulate_zoh(twin, ctrl, q0, T: float, dt: float = 1e-3, qd0=None):
    """RK4 at ``dt``, control law held over each step; returns ``(t, X)``, ``X = [q, qd, z]``.

    ``z`` (the law's integrator, 3 columns) is present only for a stateful law.
    """
    n = int(round(T / dt))
    x = np.zeros(2 * N_Q)
    x[:N_Q] = q0
    if qd0 is not None:
        x[N_Q:] = qd0
    stateful = bool(getattr(ctrl, "stateful", False))
    ctrl.reset()
    X = np.zeros((n + 1, 2 * N_Q + (3 if stateful else 0)))
    fd = twin.forward_dynamics

    def f(x, u):
        return np.concatenate([x[N_Q:], fd(x[:N_Q], x[N_Q:], u)])

    def row(x):
        return np.concatenate([x, ctrl.integral]) if stateful else x

    X[0] = row(x)
    for k in range(n):
        u = np.asarray(ctrl.step(k * dt, x[:N_Q], x[N_Q:], dt), dtype=float)
        k1 = f(x, u)
        k2 = f(x + 0.5 * dt * k1, u)
        k3 = f(x + 0.5 * dt * k2, u)
        k4 = f(x + dt * k3, u)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        X[k + 1] = row(x)
    ctrl.reset()
    return np.arange(n + 1) * dt, X


def modal_decay_rate(t, X, A_cl, *, t_from: float = 0.0) -> float:
    """``-slope`` of ``log |W^H x|`` for the dominant cluster of ``A_cl`` (see module doc)."""
    lam, V = np.linalg.eig(np.asarray(A_cl, dtype=float))
    W = np.linalg.inv(V).conj().T            # columns: left eigenvectors, W^H V = I
    top = lam.real.max()
    sel = np.abs(lam.real - top) <= 1e-6 * max(1.0, np.abs(lam).max())
    eta = X @ W[:, sel].conj()
    mag = np.linalg.norm(eta, axis=1)
    keep = (t >= t_from) & (mag > 0)
    slope = np.polyfit(t[keep], np.log(mag[keep]), 1)[0]
    return float(-slope)


def envelope_decay_rate(t, X, period: float, *, t_from: float | None = None) -> float | None:
    """``-slope`` of the log of the per-period peaks of ``|q(t)|`` after ``t_from`` (default
    half the run); ``None`` with fewer than three periods there."""
    q = np.linalg.norm(X[:, :N_Q], axis=1)
    t_from = t[-1] / 2 if t_from is None else t_from
    edges = np.arange(t_from, t[-1] - period + 1e-12, period)
    tp, vp = [], []
    for a in edges:
        m = (t >= a) & (t < a + period)
        k = np.argmax(q[m])
        tp.append(t[m][k])
        vp.append(q[m][k])
    if len(tp) < 3:
        return None
    slope = np.polyfit(np.array(tp), np.log(np.array(vp)), 1)[0]
    return float(-slope)


def predict_and_measure(twin, ctrl, q0, *, scale: float = 0.01, T: float = 20.0,
                        dt: float = 1e-3) -> dict:
    """Linear prediction of the dominant decay rate and its two measurements in a nonlinear run.

    Examples
    --------
    >>> from fmus.plant.twin import PlantTwin
    >>> from controllers import build_controller
    >>> r = predict_and_measure(PlantTwin(), build_controller("sim-fl"),
    ...                         [0.15, 0.2, 0.1, 0, 0, -0.1, -0.15], T=6.0)
    >>> abs(r["modal_rel_error"]) < 0.05
    True
    """
    K = linearize_controller(ctrl)
    cl = close_loop(exact_linearization(twin), K)
    dom = dominant(cl)
    t, X = simulate_zoh(twin, ctrl, scale * np.asarray(q0, dtype=float), T, dt)
    # the closed loop's states: plant q, qd, then the controller's z (interconnect order)
    rate_lin = -dom.sigma
    modal = modal_decay_rate(t, X, cl.A)
    out = {"initial_state_scale": scale, "duration_s": T, "dt_s": dt,
           "predicted_decay_rate_1_s": rate_lin, "dominant": dom.as_dict(),
           "modal_decay_rate_1_s": modal, "modal_rel_error": modal / rate_lin - 1.0}
    if dom.omega_d > 0:
        env = envelope_decay_rate(t, X, 2 * np.pi / dom.omega_d)
        if env is not None:
            out.update({"envelope_decay_rate_1_s": env, "envelope_rel_error": env / rate_lin - 1.0})
    return out
