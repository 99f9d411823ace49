"""Beyond the paper: a saturation-aware law, the LQR's terms by time scale scaled into the attainable wrenches.

The paper's laws (and a linear state feedback) command wrenches the six 20 N motors cannot
realize from large starts; the allocation then returns the *closest* attainable wrench, whose
direction differs from the command (the yaw torque, the smallest side of the zonotope, is the
first to be lost, and the yaw spins: issue 18's diverged runs).  This law never commands a
wrench outside the attainable set, and it decides *which* part of the command to give up, by
the paper's time-scale argument (Section III: the fast and medium-fast subsystems must be
stabilized for the slow one's reduced model to hold):

* The gain is the LQR's (:func:`controllers.lqr.design_lqr`, same settings), split by joint
  blocks (:mod:`controllers.base`) into a fast term (the platform's swing ``q4, q5`` and rates),
  a medium-fast term (the load's swing ``q6, q7``) and a slow term (the first cable and yaw
  ``q1, q2, q3``): ``u = u_f + u_m + u_s``, each ``-K_b x_b``.
* The terms are admitted in that order, each scaled by the largest ``sigma_b`` in ``[0, 1]``
  that keeps the sum inside ``margin`` times the realizable set ``{u : H u <= h}``
  (:func:`controllers.actuation.wrench_polytope` of the motors' limits)::

      u = sigma_f u_f + sigma_m u_m + sigma_s u_s,   sigma_b = max {s in [0, 1] : H (u_<b + s u_b) <= margin h}

  A scaled term keeps its direction (a scaled command is realized exactly by the allocation,
  so nothing winds up; the law has no integrator).  Inside the set every ``sigma = 1`` and the
  law *is* the LQR; near rest it is linear.  Outside, the slow term is slowed down first (a
  saturation-aware gain schedule of the slow loop), the fast one last.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .actuation import MOTOR_FORCE_MAX, PLANAR_ALLOCATION, wrench_polytope
from .base import Controller, F, GainError, M, S
from .lqr import LQR_GAINS, LqrController
from .model import NominalModel

__all__ = ["SaturationAwareController", "SATURATION_GAINS", "PRIORITIES", "admit"]

#: Orders in which the terms are admitted (by joint block): by time scale, or all at once.
PRIORITIES = {"uniform": ("all",), "timescale": ("fast", "medium", "slow")}

#: Settings accepted as "gains": the LQR's, plus the fraction of the set the command may use.
SATURATION_GAINS = {
    **LQR_GAINS,
    "wrench_margin": "fraction of each realizable-wrench facet the command may use (default 0.98)",
}

_BLOCKS = {"fast": F, "medium": M, "slow": S, "all": slice(0, 7)}


def admit(u0: np.ndarray, v: np.ndarray, H: np.ndarray, h: np.ndarray) -> float:
    """The largest ``s`` in ``[0, 1]`` with ``H (u0 + s v) <= h`` (``u0`` inside; 0 if it is not).

    Examples
    --------
    >>> H, h = wrench_polytope()          # 6 x 20 N: F_x alone up to 40 N
    >>> round(admit(np.zeros(3), np.array([80.0, 0.0, 0.0]), H, h), 12)
    0.5
    >>> admit(np.zeros(3), np.array([10.0, 0.0, 0.0]), H, h)
    1.0
    """
    hv = H @ v
    room = h - H @ u0
    if np.any(room < 0.0):
        return 0.0
    grow = hv > 0.0
    if not np.any(grow):
        return 1.0
    return float(min(1.0, max(0.0, np.min(room[grow] / hv[grow]))))


class SaturationAwareController(Controller):
    """The LQR's fast, medium-fast and slow terms admitted in turn into the attainable wrenches.

    Parameters
    ----------
    params : PlantParams or mapping, optional
        Nominal model parameters.
    gains : mapping
        The LQR's design settings (:data:`controllers.lqr.LQR_GAINS`) and ``wrench_margin``.
    envelope, reference, model
        As for :class:`controllers.lqr.LqrController`.
    allocation, f_max
        The actuators: the design and the attainable set (default eq 8, 20 N). A scenario whose
        motors differ sets ``gains: {f_max: ...}`` to the actuator's ``F_max``.
    priority : {"uniform", "timescale"}
        ``"uniform"`` (default): the whole LQR command scaled at once (its direction kept);
        ``"timescale"``: fast, then medium-fast, then slow (starves the slow loop: it recovers
        none of the seed-20250 starts, docs/controllers.md).

    Examples
    --------
    >>> ctrl = SaturationAwareController()
    >>> ctrl(0.0, [0.0] * 7, [0.0] * 7).tolist()
    [0.0, 0.0, 0.0]
    >>> u = ctrl(0.0, [0.3, -0.3, 0.3, 0.3, -0.3, 0.3, -0.3], [0.0] * 7)
    >>> bool(np.all(ctrl.H @ u <= ctrl.h + 1e-12))
    True
    """

    def __init__(
        self,
        params=None,
        gains: Mapping | None = None,
        *,
        envelope=(),
        allocation=PLANAR_ALLOCATION,
        f_max=MOTOR_FORCE_MAX,
        reference=None,
        model: NominalModel | None = None,
        priority: str = "uniform",
    ):
        gains = dict(gains or {})
        problems = [
            f"unknown saturation_aware setting {k!r} (expected {', '.join(SATURATION_GAINS)})"
            for k in sorted(set(gains) - set(SATURATION_GAINS))
        ]
        if priority not in PRIORITIES:
            problems.append(f"priority must be one of {tuple(PRIORITIES)}, got {priority!r}")
        margin = gains.pop("wrench_margin", 0.98)
        if not (isinstance(margin, (int, float)) and 0.0 < margin <= 1.0):
            problems.append(f"wrench_margin must be in (0, 1], got {margin!r}")
        fm = np.asarray(f_max, dtype=float)
        if not (np.all(np.isfinite(fm)) and np.all(fm > 0.0)):
            problems.append(f"f_max must be positive, got {f_max!r}")
        if problems:
            raise GainError(problems)
        lqr = LqrController(
            params,
            gains,
            envelope=envelope,
            allocation=allocation,
            f_max=f_max,
            reference=reference,
            model=model,
            backend="python",
        )
        self.lqr = lqr
        self.model, self.params, self.design = lqr.model, lqr.params, lqr.design
        self.gains = {**gains, "wrench_margin": float(margin)}
        self.reference = lqr.reference
        self.priority = priority
        H, h = wrench_polytope(allocation, f_max)
        self.H, self.h = H, float(margin) * h
        K = self.design.K
        self._terms = []
        for b in PRIORITIES[priority]:
            sl = _BLOCKS[b]
            self._terms.append((np.ascontiguousarray(K[:, sl]), np.ascontiguousarray(K[:, 7:][:, sl]), sl))
        #: The scale of each term at the last call (1 inside the set), in admission order.
        self.sigma = np.ones(len(self._terms))

    def terms(self, q, qd) -> list[np.ndarray]:
        """The LQR's terms ``-K_b (x_b - x_d,b)``, in admission order (their sum is the LQR's ``u``)."""
        e = np.asarray(q, dtype=float) - self.reference
        qd = np.asarray(qd, dtype=float)
        return [-(Kq @ e[sl]) - Kqd @ qd[sl] for Kq, Kqd, sl in self._terms]

    def __call__(self, t: float, q, qd) -> np.ndarray:
        u = np.zeros(3)
        for i, v in enumerate(self.terms(q, qd)):
            s = admit(u, v, self.H, self.h)
            self.sigma[i] = s
            u = u + s * v
        return u
