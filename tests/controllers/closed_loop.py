"""Closed-loop harness for the controller tests: twin + ZOH controller + RK4, allocation, KPIs.

Not a test module.  The plant is :class:`fmus.plant.twin.PlantTwin` (the same generated model
as the FMU); the controller is sampled at the integration step and held (ZOH), as in the
co-simulation at 1 kHz.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.actuation import MOTOR_FORCE_MAX
from fmus.actuator.contract import POLY_PAPER


def _poly(F):
    a, b, c, d, e = POLY_PAPER
    return (((a * F + b) * F + c) * F + d) * F + e


class Allocator:
    """Eq 10 solved exactly (the actuator FMU's solver, ``fmus/actuator/allocation.c``).

    ``F = allocator(u)``: least-norm motor forces in ``[0, f_max]`` realizing ``u``, or, when
    ``u`` is not attainable, the weighted least-squares closest wrench.  ``A`` is eq 8.
    :meth:`omega` is eq 9 clamped at its peak (12.96 N), as the actuator FMU computes it.
    """

    motors = True

    def __init__(self, lib, f_max=MOTOR_FORCE_MAX):
        self.lib = lib
        self.cfg = lib.planar6(float(f_max))
        self.A = np.array(self.cfg.matrix)
        self.F_peak = lib.poly_peak(POLY_PAPER)

    def __call__(self, u):
        rc, F, _, _, _ = self.lib.solve(self.cfg, np.asarray(u, dtype=float))
        if rc != 0:
            raise RuntimeError(f"allocation failed (rc={rc}) for u={u}")
        return F

    def omega(self, F):
        """Motor commands of eq 9, the thrust clamped to [0, F_peak]."""
        return _poly(np.clip(F, 0.0, self.F_peak))


class WrenchBox:
    """A crude actuator: each wrench component clipped to ``[-limit, limit]`` (no motors)."""

    A = np.eye(3)

    def __init__(self, limit):
        self.limit = np.asarray(limit, dtype=float)

    def __call__(self, u):
        return np.clip(u, -self.limit, self.limit)


@dataclass
class Run:
    t: np.ndarray        # (n+1,)
    x: np.ndarray        # (n+1, 14)
    u_cmd: np.ndarray    # (n, 3) commanded
    u: np.ndarray        # (n, 3) applied
    F: np.ndarray | None  # (n, 6) motor forces when an allocator was in the loop
    energy: float | None  # eq 34 over the run


def simulate(plant, ctrl, q0, T, dt=1e-3, allocator=None, F_wind_platform=(0.0, 0.0, 0.0),
             F_wind_load=(0.0, 0.0, 0.0), wind_from=0.0, wind_until=np.inf,
             stop_if_diverged=True) -> Run:
    """RK4 at ``dt`` with the controller's wrench held over each step (``ctrl.step``).

    ``allocator`` (optional) maps the commanded wrench to actuator values ``F`` with
    ``u = allocator.A @ F`` applied; the controller is told the applied wrench.  The eq 34
    energy metric ``sum_k dt sum_i F_i omega_i`` is summed when the allocator has motors
    (``allocator.motors``, ``allocator.omega``).
    """
    n = round(T / dt)
    x = np.zeros(14)
    x[:7] = q0
    X = np.zeros((n + 1, 14))
    X[0] = x
    Uc, U = np.zeros((n, 3)), np.zeros((n, 3))
    Fm = np.zeros((n, allocator.A.shape[1])) if allocator is not None else None
    motors = allocator is not None and getattr(allocator, "motors", False)
    energy = 0.0 if motors else None
    wp0, wl0 = np.asarray(F_wind_platform, float), np.asarray(F_wind_load, float)
    zero = np.zeros(3)
    fd = plant.forward_dynamics

    def f(x, u, wp, wl):
        return np.concatenate([x[7:], fd(x[:7], x[7:], u, wp, wl)])

    for k in range(n):
        t = k * dt
        wp, wl = (wp0, wl0) if wind_from <= t < wind_until else (zero, zero)
        uc = ctrl.step(t, x[:7], x[7:], dt)
        if allocator is not None:
            F = allocator(uc)
            Fm[k] = F
            u = allocator.A @ F
            if motors:
                energy += float(np.sum(F * allocator.omega(F))) * dt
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
