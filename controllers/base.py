"""The controllers' common interface, the joint blocks of the paper, gain parsing, small solves.

Conventions (the paper leaves them open; docs/controllers.md repeats them):

* ``q = [q1 .. q7]``, ``qd`` its rates, ``u = [F_x, F_y, tau_z]`` in the platform body frame
  (the plant's and the twin's conventions).
* Blocks are indexed **by joint**: slow ``s = q1, q2, q3`` (:data:`S`), fast ``f = q4, q5``
  (:data:`F`), medium-fast ``m = q6, q7`` (:data:`M`), although eq 3 writes them ``[s f m]``.
* Errors are ``q_tilde = q_d - q`` with ``q_d = 0`` unless a reference is given.

A controller is built from (nominal model parameters, gains, options).  Stateless laws are
called as ``u = ctrl(t, q, qd)``; every controller also has ``u = ctrl.step(t, q, qd, dt)``
(``u`` is held over ``[t, t + dt)``; stateful laws advance their state there),
``ctrl.applied(u_applied, saturated=None)`` (the wrench the actuators realized for the last
step and, if they report it, whether the command was attainable: for anti-windup; a no-op for
stateless laws) and ``ctrl.reset()``.  The loop is::

    u_cmd = ctrl.step(t, q, qd, dt)
    u_real, sat = actuators(u_cmd)     # allocation, saturation, failed motors, motor lag
    ctrl.applied(u_real, sat)
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

__all__ = ["Controller", "GainError", "S", "F", "M", "parse_gains", "solve2", "solve3"]

#: Slow block (first spherical joint, cable 1): q1, q2, q3.
S = slice(0, 3)
#: Fast block (second joint, the platform's swing): q4, q5.
F = slice(3, 5)
#: Medium-fast block (the load's swing): q6, q7.
M = slice(5, 7)


class GainError(ValueError):
    """Gains or options refused; ``problems`` lists every one (all are collected before raising)."""

    def __init__(self, problems: Iterable[str]):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


class Controller:
    """Base of every control law: ``u = [F_x, F_y, tau_z]`` from ``(t, q, qd)``."""

    #: True when the law has state (integral action): then drive it with :meth:`step`.
    stateful = False

    def __call__(self, t: float, q, qd) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, t: float, q, qd, dt: float) -> np.ndarray:
        """The wrench to hold over ``[t, t + dt)``; stateful laws advance their state."""
        return self(t, q, qd)

    def applied(self, u_applied, saturated: bool | None = None) -> None:
        """The wrench the actuators realized for the last :meth:`step` (anti-windup).

        ``saturated`` is the actuators' own flag (the actuator FMU's ``saturated``: the command
        was not attainable); when omitted it is inferred from ``u_applied != u_cmd``, which a
        motor lag also causes.
        """

    def reset(self) -> None:
        """Forget all state (integrators)."""


def _gain(name: str, value, n: int, problems: list) -> np.ndarray | None:
    """A gain as an n x n matrix from a scalar, n diagonal entries or an n x n matrix."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        problems.append(f"gain {name}: not numeric: {value!r}")
        return None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n):
        problems.append(f"gain {name}: expected {n} diagonal entries or a {n}x{n} matrix, got shape {a.shape}")
        return None
    if not np.all(np.isfinite(a)):
        problems.append(f"gain {name}: not finite: {a.tolist()}")
        return None
    return a


def parse_gains(
    gains: Mapping | None, sizes: Mapping[str, int], optional: Mapping[str, int] | None = None
) -> dict[str, np.ndarray]:
    """Check a gains mapping against the expected names and sizes; return square matrices.

    Raises :class:`GainError` listing every missing, unknown or malformed gain.

    Examples
    --------
    >>> g = parse_gains({"K_p": [1, 2]}, {"K_p": 2})
    >>> g["K_p"].tolist()
    [[1.0, 0.0], [0.0, 2.0]]
    """
    gains = dict(gains or {})
    optional = dict(optional or {})
    problems: list[str] = []
    out: dict[str, np.ndarray] = {}
    for name in sorted(set(gains) - set(sizes) - set(optional)):
        problems.append(f"unknown gain {name!r} (expected {', '.join([*sizes, *optional])})")
    for name, n in sizes.items():
        if name not in gains:
            problems.append(f"missing gain {name!r}")
            continue
        a = _gain(name, gains[name], n, problems)
        if a is not None:
            out[name] = a
    for name, n in optional.items():
        if gains.get(name) is not None:
            a = _gain(name, gains[name], n, problems)
            if a is not None:
                out[name] = a
    if problems:
        raise GainError(problems)
    return out


def solve2(a, b) -> tuple[float, float]:
    """Solve ``A x = b``, 2x2, with ``a`` the 4 entries of ``A`` row-major (Python floats).

    Cramer's rule on floats: at this size numpy's per-call overhead (~7 us for
    ``np.linalg.solve``) dwarfs the arithmetic.

    Examples
    --------
    >>> solve2([2.0, 0.0, 0.0, 4.0], [1.0, 1.0])
    (0.5, 0.25)
    """
    a11, a12, a21, a22 = a
    x, y = b
    det = a11 * a22 - a12 * a21
    if det == 0.0:
        raise np.linalg.LinAlgError(f"singular 2x2 control matrix {[[a11, a12], [a21, a22]]}")
    return (a22 * x - a12 * y) / det, (a11 * y - a21 * x) / det


def solve3(a, b) -> tuple[float, float, float]:
    """Solve ``A x = b``, 3x3, with ``a`` the 9 entries of ``A`` row-major (Python floats).

    Examples
    --------
    >>> solve3([2.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0])
    (0.5, 0.25, 1.0)
    """
    a_, b_, c, d, e, f, g, h, i = a
    x, y, z = b
    m1, m2, m3 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a_ * m1 + b_ * m2 + c * m3
    if det == 0.0:
        raise np.linalg.LinAlgError(f"singular 3x3 control matrix {list(a)}")
    return (
        (x * m1 + b_ * (f * z - y * i) + c * (y * h - e * z)) / det,
        (a_ * (y * i - f * z) + x * m2 + c * (d * z - y * g)) / det,
        (a_ * (e * z - y * h) + b_ * (y * g - d * z) + x * m3) / det,
    )
