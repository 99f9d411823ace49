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

from dataclasses import dataclass

import numpy as np

from .closed_loop import close_loop, dominant, linearize_controller
from .exact import exact_linearization
from .names import N_Q

__all__ = ["LoopRun", "simulate_zoh", "modal_decay_rate", "envelope_decay_rate", "predict_and_measure"]


@dataclass
class LoopRun:
    """A nonlinear closed-loop run of :func:`simulate_zoh`.

    Attributes
    ----------
    t : (n+1,) array
        Times ``k dt``.
    X : (n+1, 14) or (n+1, 17) array
        ``[q, qd]``, then the law's integrator ``z`` (3 columns) for a stateful law.
    u_cmd, u : (n, 3) arrays
        The wrench the law commanded over each step, and the wrench applied (the actuator's).
    F : (n, m) array or None
        The actuator's values over each step (motor forces) when an actuator is in the loop.
    energy : float or None
        Eq 34, ``sum_k dt sum_i F_i omega_i``, when the actuator has motors (``omega``).
    """

    t: np.ndarray
    X: np.ndarray
    u_cmd: np.ndarray
    u: np.ndarray
    F: np.ndarray | None
    energy: float | None


def simulate_zoh(
    twin,
    ctrl,
    q0,
    T: float,
    dt: float = 1e-3,
    qd0=None,
    *,
    actuator=None,
    wind_platform=(0.0, 0.0, 0.0),
    wind_load=(0.0, 0.0, 0.0),
    wind_from: float = 0.0,
    wind_until: float = np.inf,
) -> LoopRun:
    """The closed loop in the time domain: RK4 at ``dt``, the control law held over each step.

    The law is sampled at the start of each step (``ctrl.step``) and held (ZOH), as the
    co-simulation does at 1 kHz; it is then told the wrench applied (``ctrl.applied``, its
    anti-windup), as the actuator FMU's output tells it in the co-simulation.

    Parameters
    ----------
    twin : fmus.plant.twin.PlantTwin
        The plant (the same generated model as the plant FMU).
    ctrl : controllers.Controller
        The law; reset before and after the run.
    q0, qd0 : 7 floats
        Initial joint angles and rates (``qd0`` default 0).
    T, dt : float
        Duration and step (s).
    actuator : optional
        Between the law and the plant: ``actuator(u_cmd) -> F`` (the actuator's values, e.g.
        motor forces) with ``actuator.A`` mapping them to the applied wrench ``u = A @ F``; and,
        when it has motors, ``actuator.omega(F)`` (their commands, eq 9) for the eq 34 energy.
        None: the wrench is applied as commanded.
    wind_platform, wind_load : 3 floats
        Constant wind forces on the platform and on the load (world axes, N), applied for
        ``wind_from <= t < wind_until``.

    Examples
    --------
    >>> from fmus.plant.twin import PlantTwin
    >>> from controllers import build_controller
    >>> run = simulate_zoh(PlantTwin(), build_controller("sim-pd"), np.zeros(7), T=0.01,
    ...                    wind_platform=(3.8, 3.8, 0.0))
    >>> run.X.shape, run.u.shape, run.F is None
    ((11, 14), (10, 3), True)
    """
    n = int(round(T / dt))
    x = np.zeros(2 * N_Q)
    x[:N_Q] = q0
    if qd0 is not None:
        x[N_Q:] = qd0
    stateful = bool(getattr(ctrl, "stateful", False))
    ctrl.reset()
    X = np.zeros((n + 1, 2 * N_Q + (3 if stateful else 0)))
    U_cmd, U = np.zeros((n, 3)), np.zeros((n, 3))
    Fs = np.zeros((n, np.shape(actuator.A)[1])) if actuator is not None else None
    motors = actuator is not None and hasattr(actuator, "omega")
    energy = 0.0 if motors else None
    wp0, wl0 = np.asarray(wind_platform, dtype=float), np.asarray(wind_load, dtype=float)
    calm = np.zeros(3)
    fd = twin.forward_dynamics

    def f(x, u, wp, wl):
        return np.concatenate([x[N_Q:], fd(x[:N_Q], x[N_Q:], u, wp, wl)])

    def row(x):
        return np.concatenate([x, ctrl.integral]) if stateful else x

    X[0] = row(x)
    for k in range(n):
        t = k * dt
        wp, wl = (wp0, wl0) if wind_from <= t < wind_until else (calm, calm)
        u_cmd = np.asarray(ctrl.step(t, x[:N_Q], x[N_Q:], dt), dtype=float)
        u = u_cmd
        if actuator is not None:
            F = actuator(u_cmd)
            Fs[k] = F
            u = actuator.A @ F
            if motors:
                energy += float(np.sum(F * actuator.omega(F))) * dt
        ctrl.applied(u)
        U_cmd[k], U[k] = u_cmd, u
        k1 = f(x, u, wp, wl)
        k2 = f(x + 0.5 * dt * k1, u, wp, wl)
        k3 = f(x + 0.5 * dt * k2, u, wp, wl)
        k4 = f(x + dt * k3, u, wp, wl)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        X[k + 1] = row(x)
    ctrl.reset()
    return LoopRun(np.arange(n + 1) * dt, X, U_cmd, U, Fs, energy)


def modal_decay_rate(t, X, A_cl, *, t_from: float = 0.0) -> float:
    """``-slope`` of ``log |W^H x|`` for the dominant cluster of ``A_cl`` (see module doc)."""
    lam, V = np.linalg.eig(np.asarray(A_cl, dtype=float))
    W = np.linalg.inv(V).conj().T  # columns: left eigenvectors, W^H V = I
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


def predict_and_measure(twin, ctrl, q0, *, scale: float = 0.01, T: float = 20.0, dt: float = 1e-3) -> dict:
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
    run = simulate_zoh(twin, ctrl, scale * np.asarray(q0, dtype=float), T, dt)
    t, X = run.t, run.X
    # the closed loop's states: plant q, qd, then the controller's z (interconnect order)
    rate_lin = -dom.sigma
    modal = modal_decay_rate(t, X, cl.A)
    out = {
        "initial_state_scale": scale,
        "duration_s": T,
        "dt_s": dt,
        "predicted_decay_rate_1_s": rate_lin,
        "dominant": dom.as_dict(),
        "modal_decay_rate_1_s": modal,
        "modal_rel_error": modal / rate_lin - 1.0,
    }
    if dom.omega_d > 0:
        env = envelope_decay_rate(t, X, 2 * np.pi / dom.omega_d)
        if env is not None:
            out.update({"envelope_decay_rate_1_s": env, "envelope_rel_error": env / rate_lin - 1.0})
    return out
