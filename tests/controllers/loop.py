"""What the controller tests put in the project's one closed loop (slungload.analysis): actuators.

Not a test module, and no simulator: the runs are :func:`slungload.analysis.prediction.simulate_zoh`
(the plant twin, RK4, the law in ZOH) with one of these actuators between law and plant, the
eigenvalues those of :func:`slungload.analysis.close_loop` (the exact linearization and the law
linearized through its interface), the settling time :func:`cosim.observe.kpi.response_time`.
"""

from __future__ import annotations

import numpy as np

from controllers.actuation import MOTOR_FORCE_MAX
from cosim.observe.kpi import response_time
from fmus.actuator.contract import POLY_PAPER
from slungload.analysis import close_loop, exact_linearization, linearize_controller
from slungload.analysis.closed_loop import closed_loop_eigenvalues


def _poly(F):
    a, b, c, d, e = POLY_PAPER
    return (((a * F + b) * F + c) * F + d) * F + e


class Allocator:
    """Eq 10 solved exactly (the actuator FMU's solver, ``fmus/actuator/allocation.c``).

    ``F = allocator(u)``: least-norm motor forces in ``[0, f_max]`` realizing ``u``, or, when
    ``u`` is not attainable, the weighted least-squares closest wrench.  ``A`` is eq 8.
    :meth:`omega` is eq 9 clamped at its peak (12.96 N), as the actuator FMU computes it.
    """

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


def loop_eigenvalues(plant, ctrl) -> np.ndarray:
    """Eigenvalues of the linear closed loop at rest (the law's integrators included)."""
    return closed_loop_eigenvalues(close_loop(exact_linearization(plant), linearize_controller(ctrl)))


def settling_time(run, j: int, frac: float = 0.01) -> float | None:
    """When joint ``j`` (0-based) of ``run`` stays within ``frac`` of its peak ``|q_j|`` (None: never)."""
    x = run.X[:, j]
    return response_time(run.t, x, frac * np.abs(x).max())
