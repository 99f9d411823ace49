"""Equilibria of the plant under constant inputs, and the constant inputs that hold a configuration.

An equilibrium is a configuration ``q`` at rest (``qd = 0``) where the generalized forces balance,
``r(q) = J^T u + Jp^T F_wind_platform + Jl^T F_wind_load - g(q) = 0`` (gravity with the constant
suspension acceleration).  :func:`find_equilibrium` solves ``r(q) = 0`` for given inputs by
Newton's method with a minimum-norm step, so a neutral direction (the yaw ``q3`` without a yaw
torque: no restoring moment) does not move once the other joints have settled;
:func:`holding_inputs` solves the converse, linear, problem: which constant inputs make a given
``q`` an equilibrium.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .names import ALL_INPUTS, N_Q, WRENCH

__all__ = [
    "OperatingPoint",
    "set_integral",
    "find_equilibrium",
    "closed_loop_equilibrium",
    "holding_inputs",
    "static_residual",
]

_Z3 = (0.0, 0.0, 0.0)


def set_integral(ctrl, z, t: float = 0.0) -> None:
    """Put a stateful law's integrator at ``z`` through its public interface (:mod:`.closed_loop`)."""
    z = np.asarray(z, dtype=float)
    ctrl.reset()
    q = np.asarray(ctrl.reference, dtype=float).copy()
    q[:3] -= z  # the slow joints q_s = q[0:3]
    ctrl.step(t, q, np.zeros(N_Q), 1.0)
    got = ctrl.integral
    if not np.allclose(got, z, rtol=1e-12, atol=1e-15):
        raise TypeError(
            f"{type(ctrl).__name__}: one step of dt = 1 from q_s = q_d,s - z did not "
            f"set the integral to z = {z.tolist()} (got {got.tolist()}); the law "
            "does not integrate q_d,s - q_s as eq 36"
        )


def _v3(x) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"expected 3 components, got {a.tolist()}")
    return a


@dataclass(frozen=True)
class OperatingPoint:
    """A configuration at rest and the constant inputs applied there.

    Attributes
    ----------
    q : (7,) array
        Joint angles (rad); the rates are zero.
    u : (3,) array
        Wrench ``[F_x, F_y, tau_z]`` (platform body frame).
    F_wind_platform, F_wind_load, a_suspension : (3,) arrays
        World-axes disturbance inputs of the plant FMU.
    residual : float
        ``max |qdd|`` at this point (rad/s^2): 0 for an exact equilibrium.
    notes : tuple of str
        What the solver had to decide (e.g. a neutral yaw held at its guess).
    """

    q: np.ndarray
    u: np.ndarray = field(default_factory=lambda: np.zeros(3))
    F_wind_platform: np.ndarray = field(default_factory=lambda: np.zeros(3))
    F_wind_load: np.ndarray = field(default_factory=lambda: np.zeros(3))
    a_suspension: np.ndarray = field(default_factory=lambda: np.zeros(3))
    residual: float = 0.0
    notes: tuple = ()

    @classmethod
    def rest(cls) -> "OperatingPoint":
        """The zero equilibrium: hanging straight down, all inputs zero."""
        return cls(np.zeros(N_Q))

    def inputs(self) -> dict[str, float]:
        """The plant FMU's input values at this point (names of ``ALL_INPUTS``)."""
        vals = np.concatenate([self.u, self.F_wind_platform, self.F_wind_load, self.a_suspension])
        return dict(zip(ALL_INPUTS, (float(v) for v in vals)))

    def as_dict(self) -> dict:
        """JSON-ready description."""
        return {
            "q_rad": [float(v) for v in self.q],
            **self.inputs(),
            "residual_rad_s2": float(self.residual),
            "notes": list(self.notes),
        }


def static_residual(twin, q, u=_Z3, F_wind_platform=_Z3, F_wind_load=_Z3, a_suspension=_Z3):
    """``r(q) = J^T u + Jp^T F_wind_platform + Jl^T F_wind_load - g(q)`` (N m per joint)."""
    z = np.zeros(N_Q)
    terms = twin.dynamics_terms(q, z, a_suspension)
    return twin.generalized_force(q, z, u, F_wind_platform, F_wind_load, terms=terms) - terms[1]


def _jacobian(fun, x, eps=1e-6):
    cols = []
    for j in range(x.size):
        dx = np.zeros(x.size)
        dx[j] = eps
        cols.append((fun(x + dx) - fun(x - dx)) / (2 * eps))
    return np.column_stack(cols)


def _newton(res, x0, tol: float, max_iter: int, what: str):
    """Damped Newton with minimum-norm steps; returns (x, r, null-space rows of the Jacobian)."""
    x = np.array(x0, dtype=float)
    r = res(x)
    null = np.zeros((0, x.size))
    for _ in range(max_iter):
        K = _jacobian(res, x)
        U, s, Vt = np.linalg.svd(K)
        keep = s > 1e-9 * s[0]
        null = Vt[~keep]
        dx = -(Vt[keep].T @ ((U[:, keep].T @ r) / s[keep]))
        step = 1.0
        while True:  # damped step: never increase the residual
            r_new = res(x + step * dx)
            if np.linalg.norm(r_new) <= np.linalg.norm(r) or np.linalg.norm(r) < tol or step < 1e-4:
                break
            step /= 2
        x, r = x + step * dx, r_new
        if np.max(np.abs(dx)) * step < 1e-13 or np.max(np.abs(r)) < tol:
            return x, r, null
    raise RuntimeError(
        f"no equilibrium found for {what} (max |r| = {np.max(np.abs(r)):.3g} N m after {max_iter} steps)"
    )


def find_equilibrium(
    twin,
    u=_Z3,
    F_wind_platform=_Z3,
    F_wind_load=_Z3,
    a_suspension=_Z3,
    *,
    q_guess=None,
    tol: float = 1e-12,
    max_iter: int = 50,
) -> OperatingPoint:
    """The equilibrium of ``twin`` under constant inputs, by Newton's method from ``q_guess``.

    The step is the minimum-norm least-squares solution of ``K dq = -r`` (``K = dr/dq`` by
    central differences), with singular values below ``1e-9 max`` dropped: along a direction
    without restoring force (the yaw ``q3`` under zero yaw torque) every value is an equilibrium;
    the one returned stays near the guess, and a note says so.

    Raises
    ------
    RuntimeError
        No convergence (the inputs may exceed what any configuration can balance).

    Examples
    --------
    >>> from fmus.plant.twin import PlantTwin
    >>> op = find_equilibrium(PlantTwin(backend="python"), F_wind_platform=[3.8, 0.0, 0.0])
    >>> bool(op.q[1] < -0.05 and op.residual < 1e-9)   # swings downwind (q2 < 0 moves to +x)
    True
    """
    ins = dict(
        u=_v3(u), F_wind_platform=_v3(F_wind_platform), F_wind_load=_v3(F_wind_load), a_suspension=_v3(a_suspension)
    )
    q0 = np.zeros(N_Q) if q_guess is None else np.array(q_guess, dtype=float)
    q, _, null = _newton(
        lambda x: static_residual(twin, x, **ins), q0, tol, max_iter, f"inputs {ins} from q = {q0.tolist()}"
    )
    notes = []
    for v in null:
        j = int(np.argmax(np.abs(v)))
        notes.append(
            f"neutral direction (no restoring force) along q[{j + 1}]: any value is an "
            f"equilibrium; this one has {q[j]:.6g} rad (from the guess)"
        )
    qdd = twin.forward_dynamics(
        q, np.zeros(N_Q), ins["u"], ins["F_wind_platform"], ins["F_wind_load"], ins["a_suspension"]
    )
    return OperatingPoint(q, residual=float(np.max(np.abs(qdd))), notes=tuple(notes), **ins)


def closed_loop_equilibrium(
    twin,
    ctrl,
    F_wind_platform=_Z3,
    F_wind_load=_Z3,
    a_suspension=_Z3,
    *,
    q_guess=None,
    tol: float = 1e-11,
    max_iter: int = 50,
):
    """The rest point of plant + control law under constant disturbances.

    A stateless law: ``q`` with ``r(q, u = ctrl(q, 0)) = 0``.  A law with slow integral action
    (eq 36): the integrator forces ``q_s = q_d,s``, and the unknowns are ``q4..q7`` and the
    integrator value ``z``.

    Returns
    -------
    (OperatingPoint, numpy.ndarray or None)
        The plant's operating point (``u`` the law's wrench there) and ``z`` (None if stateless).
    """
    ins = dict(F_wind_platform=_v3(F_wind_platform), F_wind_load=_v3(F_wind_load), a_suspension=_v3(a_suspension))
    z0 = np.zeros(N_Q)
    stateful = bool(getattr(ctrl, "stateful", False))
    q_guess = np.zeros(N_Q) if q_guess is None else np.asarray(q_guess, dtype=float)
    if not stateful:

        def split(x):
            return x, None

        x0 = q_guess
    else:
        ref = np.asarray(ctrl.reference, dtype=float)

        def split(x):
            return np.concatenate([ref[:3], x[:4]]), x[4:]

        x0 = np.concatenate([q_guess[3:], np.zeros(3)])

    def wrench(q, z):
        if z is not None:
            set_integral(ctrl, z)
        return np.asarray(ctrl(0.0, q, z0), dtype=float)

    def res(x):
        q, z = split(x)
        return static_residual(twin, q, wrench(q, z), **ins)

    x, _, _ = _newton(res, x0, tol, max_iter, f"the closed loop under {ins}")
    q, z = split(x)
    u = wrench(q, z)
    if stateful:
        ctrl.reset()
    qdd = twin.forward_dynamics(q, z0, u, ins["F_wind_platform"], ins["F_wind_load"], ins["a_suspension"])
    return OperatingPoint(q, u=u, residual=float(np.max(np.abs(qdd))), **ins), z


def holding_inputs(twin, q, free: Sequence[str] = WRENCH, fixed: dict | None = None):
    """The constant inputs (names in ``free``) that best make ``q`` an equilibrium.

    The residual is linear in the inputs, so this is a linear least-squares problem
    ``min || r(q) ||``; inputs not in ``free`` take their value from ``fixed`` (default 0).

    Returns
    -------
    (OperatingPoint, numpy.ndarray)
        The point (``residual`` = ``max |qdd|`` left over; 0 when ``q`` can be held exactly) and
        the generalized-force residual (N m per joint).

    Examples
    --------
    >>> from fmus.plant.twin import PlantTwin
    >>> op, r = holding_inputs(PlantTwin(backend="python"), [0, 0.19, 0, 0, 0.01, 0, -0.20])
    >>> round(float(op.u[0]), 2), bool(op.residual > 1e-3)   # close, but not exact
    (-11.1, True)
    """
    q = np.asarray(q, dtype=float)
    unknown = [n for n in free if n not in ALL_INPUTS]
    if unknown:
        raise ValueError(f"unknown inputs {unknown}; expected names of {ALL_INPUTS}")
    base = np.zeros(len(ALL_INPUTS))
    for k, v in (fixed or {}).items():
        base[ALL_INPUTS.index(k)] = float(v)

    def point(vals):
        return OperatingPoint(q, u=vals[0:3], F_wind_platform=vals[3:6], F_wind_load=vals[6:9], a_suspension=vals[9:12])

    def resid(vals):
        p = point(vals)
        return static_residual(twin, q, p.u, p.F_wind_platform, p.F_wind_load, p.a_suspension)

    r0 = resid(base)
    cols = []
    for n in free:  # exact: r is affine in the forces; a_suspension as well
        e = base.copy()
        e[ALL_INPUTS.index(n)] += 1.0
        cols.append(resid(e) - r0)
    G = np.column_stack(cols)
    x = np.linalg.lstsq(G, -r0, rcond=None)[0]
    vals = base.copy()
    for n, v in zip(free, x):
        vals[ALL_INPUTS.index(n)] = v
    r = resid(vals)
    p = point(vals)
    qdd = twin.forward_dynamics(q, np.zeros(N_Q), p.u, p.F_wind_platform, p.F_wind_load, p.a_suspension)
    return replace(p, residual=float(np.max(np.abs(qdd)))), r
