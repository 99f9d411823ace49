"""Closed-loop harness for the controller tests: twin + ZOH controller + RK4, allocation, KPIs.

Not a test module.  The plant is :class:`fmus.plant.twin.PlantTwin` (the same generated model
as the FMU); the controller is sampled at the integration step and held (ZOH), as in the
co-simulation at 1 kHz.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from controllers.actuation import MOTOR_FORCE_MAX, PLANAR_ALLOCATION

#: Motor polynomial of eq 9 (normalized speed command from thrust), a .. e.
MOTOR_POLY = (-0.05252, 1.399, -13.69, 107.2, 979.5)


def motor_command(F):
    """omega_i = a F^4 + b F^3 + c F^2 + d F + e (eq 9)."""
    a, b, c, d, e = MOTOR_POLY
    return (((a * F + b) * F + c) * F + d) * F + e


class MinNormAllocator:
    """Min-norm bounded allocation (eq 10): ``min ||A F - u||`` first, then ``||F||``.

    The two objectives are stacked with weight ``w`` on the wrench residual and solved by
    bounded-variable least squares (scipy ``lsq_linear``); failed motors have ``f_max = 0``.
    """

    def __init__(self, A=PLANAR_ALLOCATION, f_max=MOTOR_FORCE_MAX, w=1e4):
        self.A = np.asarray(A, dtype=float)
        n = self.A.shape[1]
        self.hi = np.broadcast_to(np.asarray(f_max, dtype=float), (n,)).copy()
        self.w = w
        self._W = np.vstack([w * self.A, np.eye(n)])
        self._b = np.zeros(3 + n)

    def __call__(self, u):
        self._b[:3] = self.w * np.asarray(u, dtype=float)
        fixed = self.hi <= 0
        lo = np.zeros_like(self.hi)
        hi = np.where(fixed, 1e-12, self.hi)
        return lsq_linear(self._W, self._b, bounds=(lo, hi), method="bvls").x


@dataclass
class Run:
    t: np.ndarray        # (n+1,)
    x: np.ndarray        # (n+1, 14)
    u_cmd: np.ndarray    # (n, 3) commanded
    u: np.ndarray        # (n, 3) applied
    F: np.ndarray | None  # (n, 6) motor forces when an allocator was in the loop
    energy: float | None  # eq 34 over the run


def simulate(plant, ctrl, q0, T, dt=1e-3, allocator=None, F_wind_platform=(0.0, 0.0, 0.0),
             F_wind_load=(0.0, 0.0, 0.0), wind_from=0.0, stop_if_diverged=True) -> Run:
    """RK4 at ``dt`` with the controller's wrench held over each step (``ctrl.step``)."""
    n = int(round(T / dt))
    x = np.zeros(14)
    x[:7] = q0
    X = np.zeros((n + 1, 14))
    X[0] = x
    Uc, U = np.zeros((n, 3)), np.zeros((n, 3))
    Fm = np.zeros((n, 6)) if allocator is not None else None
    energy = 0.0 if allocator is not None else None
    wp0, wl0 = np.asarray(F_wind_platform, float), np.asarray(F_wind_load, float)
    zero = np.zeros(3)
    fd = plant.forward_dynamics

    def f(x, u, wp, wl):
        return np.concatenate([x[7:], fd(x[:7], x[7:], u, wp, wl)])

    for k in range(n):
        t = k * dt
        wp, wl = (wp0, wl0) if t >= wind_from else (zero, zero)
        uc = ctrl.step(t, x[:7], x[7:], dt)
        if allocator is not None:
            F = allocator(uc)
            Fm[k] = F
            u = allocator.A @ F
            energy += float(np.sum(F * motor_command(F))) * dt
        else:
            u = uc
        ctrl.applied(u)
        Uc[k], U[k] = uc, u
        k1 = f(x, u, wp, wl)
        k2 = f(x + 0.5 * dt * k1, u, wp, wl)
        k3 = f(x + 0.5 * dt * k2, u, wp, wl)
        k4 = f(x + dt * k3, u, wp, wl)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        X[k + 1] = x
        if stop_if_diverged and not (np.all(np.isfinite(x)) and np.abs(x[:7]).max() < 3.0):
            raise AssertionError(f"closed loop diverged at t={t:.3f}: q={x[:7]}")
    return Run(np.arange(n + 1) * dt, X, Uc, U, Fm, energy)


def response_time(t, x, frac=0.01):
    """Earliest time after which ``|x|`` stays within ``frac`` of its peak ``|x|`` (None: never).

    The band is about the zero equilibrium, as cosim's provisional KPI.
    """
    band = frac * np.abs(x).max()
    outside = np.flatnonzero(np.abs(x) > band)
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return None
    return float(t[outside[-1] + 1])


def closed_loop_matrix(plant, ctrl, eps=1e-6) -> np.ndarray:
    """A_cl = d/dx [qd; qdd(q, qd, u(q, qd))] at the origin by central differences (14x14)."""
    A = np.zeros((14, 14))

    def f(x):
        u = ctrl(0.0, x[:7], x[7:])
        return np.concatenate([x[7:], plant.forward_dynamics(x[:7], x[7:], u)])

    for j in range(14):
        d = np.zeros(14)
        d[j] = eps
        A[:, j] = (f(d) - f(-d)) / (2 * eps)
    return A
