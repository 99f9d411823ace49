"""Modes of a linear model: frequencies, damping, shapes, time-scale classes and their separation.

A mode is an eigenvalue of ``A`` with ``Im >= 0`` (a complex pair counted once) and the joint-angle
part ``v_q`` of its eigenvector.  Its *participation* of joint ``i`` is ``|v_i|^2 / sum |v_j|^2``
(all joints are angles in rad, so the shares are comparable), and its class is the paper's time
scale (Section II.A, eq 2) whose joints take the largest share: slow ``q1-q3``, fast ``q4-q5``,
medium-fast ``q6-q7``.  Eigenvalues within ``1e-6`` relative of each other (the x- and y-plane
swings of the symmetric plant) form a cluster whose eigenvectors are rotated to separate the two
planes (the basis that makes the y-plane share ``q1, q4, q6`` stationary), so each mode swings
in one plane when it can.

The *separation* of two classes is the lowest frequency of the faster class over the highest of
the slower one (non-neutral modes only).  The composite controller assumes each faster
subsystem at equilibrium on the slower one's time scale; :data:`MIN_SEPARATION` (3, the least
factor usually asked of cascaded loops; a singular-perturbation argument wants far more) is the
ratio below which :func:`separation` warns.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .names import JOINT_GROUPS, N_Q, Q_NAMES

__all__ = ["Mode", "TimeScaleWarning", "MIN_SEPARATION", "CLASS_ORDER", "modes", "separation", "q_indices"]

#: Classes from slow to fast (the order the paper assumes).
CLASS_ORDER = ("slow", "medium-fast", "fast")
#: Separation ratio below which the time scales count as too close.
MIN_SEPARATION = 3.0
_PLANES = {"y": (0, 3, 5), "x": (1, 4, 6), "yaw": (2,)}  # joints swinging in each plane at rest


class TimeScaleWarning(UserWarning):
    """Two time scales are too close (or out of order) for the composite assumption."""


@dataclass(frozen=True)
class Mode:
    """One mode (a complex pair counted once).

    Attributes
    ----------
    eigenvalue : complex
        With ``Im >= 0``.
    omega_rad_s, zeta : float
        ``|lambda|`` and ``-Re(lambda) / |lambda|`` (``zeta`` is ``nan`` for ``lambda = 0``).
    shape : (7,) complex array
        Joint-angle part of the eigenvector, largest entry 1.
    participation : (7,) array
        Share of each joint (sums to 1).
    cls : str
        ``"slow"``, ``"medium-fast"`` or ``"fast"``.
    dominant_joints : tuple of str
        Joints with at least half the largest share, largest first (``"q2"`` style).
    plane : str
        ``"x"`` (q2, q5, q7), ``"y"`` (q1, q4, q6), ``"yaw"`` (q3) or ``"mixed"`` (below 90 %).
    neutral : bool
        ``|lambda|`` below the tolerance (no restoring force, e.g. the yaw at rest).
    multiplicity : int
        Algebraic multiplicity of a neutral eigenvalue (2 for a free rigid-body rotation).
    """

    eigenvalue: complex
    omega_rad_s: float
    zeta: float
    shape: np.ndarray = field(repr=False)
    participation: np.ndarray = field(repr=False)
    cls: str = ""
    dominant_joints: tuple = ()
    plane: str = ""
    neutral: bool = False
    multiplicity: int = 1

    @property
    def group_shares(self) -> dict[str, float]:
        return {g: float(self.participation[list(ix)].sum()) for g, ix in JOINT_GROUPS.items()}

    def as_dict(self) -> dict:
        """JSON-ready (``zeta`` ``None`` when undefined)."""
        return {
            "omega_rad_s": float(self.omega_rad_s),
            "f_hz": float(self.omega_rad_s / (2 * np.pi)),
            "zeta": None if not np.isfinite(self.zeta) else float(self.zeta),
            "re": float(self.eigenvalue.real),
            "im": float(self.eigenvalue.imag),
            "class": self.cls,
            "dominant_joints": list(self.dominant_joints),
            "plane": self.plane,
            "neutral": self.neutral,
            "multiplicity": self.multiplicity,
            "participation": {f"q{i + 1}": float(p) for i, p in enumerate(self.participation)},
            "shape": {f"q{i + 1}": [float(v.real), float(v.imag)] for i, v in enumerate(self.shape)},
        }


def q_indices(labels) -> list[int]:
    """Positions of the joint angles ``q[1]..q[7]`` among state labels (prefixes allowed,
    e.g. ``plant_q[1]`` of an interconnection)."""
    out = []
    for name in Q_NAMES:
        hits = [
            i for i, lab in enumerate(labels) if lab == name or lab.endswith("_" + name) or lab.endswith("." + name)
        ]
        if len(hits) != 1:
            raise ValueError(f"state {name!r} not found once among the states {list(labels)}")
        out.append(hits[0])
    return out


def _describe(lam: complex, v: np.ndarray, neutral: bool, mult: int) -> Mode:
    share = np.abs(v) ** 2
    share = share / share.sum() if share.sum() > 0 else share
    k = int(np.argmax(np.abs(v)))
    shape = v / v[k] if abs(v[k]) > 0 else v
    groups = {g: share[list(ix)].sum() for g, ix in JOINT_GROUPS.items()}
    cls = max(CLASS_ORDER, key=lambda g: groups[g])
    order = np.argsort(-share)
    dom = tuple(f"q{i + 1}" for i in order if share[i] >= 0.5 * share[order[0]])
    planes = {p: share[list(ix)].sum() for p, ix in _PLANES.items()}
    best = max(planes, key=planes.get)
    omega = abs(lam)
    zeta = -lam.real / omega if omega > 0 and not neutral else float("nan")
    if np.isfinite(zeta) and abs(zeta) < 1e-12:
        zeta = 0.0  # undamped: rounding noise of the eigenvalue solver
    return Mode(
        complex(lam),
        float(omega),
        float(zeta),
        shape,
        share,
        cls,
        dom,
        best if planes[best] >= 0.9 else "mixed",
        neutral,
        mult,
    )


def _split_planes(V: np.ndarray) -> np.ndarray:
    """A basis of span(V) (columns: joint-angle parts) that makes the y-plane share stationary."""
    from scipy.linalg import eigh

    P = np.zeros(N_Q)
    P[list(_PLANES["y"])] = 1.0
    G = V.conj().T @ (P[:, None] * V)
    N = V.conj().T @ V
    _, c = eigh(G, N)
    return V @ c


def modes(sys_or_A, state_labels=None, *, tol: float = 1e-7, cluster_rtol: float = 1e-6):
    """The modes of a linear model, slowest first.

    Parameters
    ----------
    sys_or_A : control.StateSpace or (n, n) array
        With states named ``q[1]..q[7]`` (possibly prefixed); an array is taken as
        ``x = [q, qd, ...]``.
    tol : float
        ``|lambda|`` below ``tol * max(1, max |lambda|)`` counts as neutral.
    cluster_rtol : float
        Relative distance within which eigenvalues form one cluster (degenerate pairs).

    Returns
    -------
    list of Mode

    Examples
    --------
    >>> import numpy as np
    >>> A = np.zeros((14, 14)); A[:7, 7:] = np.eye(7)
    >>> A[7:, :7] = -np.diag([4.0, 4.0, 0.0, 400.0, 400.0, 25.0, 25.0])
    >>> [(round(m.omega_rad_s, 3), m.cls) for m in modes(A)]  # doctest: +NORMALIZE_WHITESPACE
    [(0.0, 'slow'), (2.0, 'slow'), (2.0, 'slow'), (5.0, 'medium-fast'), (5.0, 'medium-fast'),
     (20.0, 'fast'), (20.0, 'fast')]
    """
    if hasattr(sys_or_A, "A"):
        A = np.asarray(sys_or_A.A, dtype=float)
        labels = state_labels or list(sys_or_A.state_labels)
        iq = q_indices(labels)
    else:
        A = np.asarray(sys_or_A, dtype=float)
        iq = q_indices(state_labels) if state_labels else list(range(N_Q))
    lam, V = np.linalg.eig(A)
    scale = max(1.0, float(np.max(np.abs(lam))))
    neutral = np.abs(lam) < tol * scale
    out: list[Mode] = []
    if neutral.any():
        # one mode per independent neutral direction (a free rotation: a Jordan block of 2)
        Vn = V[:, neutral]
        U, s, _ = np.linalg.svd(Vn[iq], full_matrices=False)
        rank = max(1, int(np.sum(s > 1e-6 * s[0]))) if s.size and s[0] > 0 else 1
        for j in range(rank):
            out.append(_describe(0j, U[:, j], True, int(neutral.sum()) // rank))
    used = neutral.copy()
    idx = [i for i in np.argsort(np.abs(lam)) if not neutral[i] and lam[i].imag >= -1e-12 * scale]
    for i in idx:
        if used[i]:
            continue
        near = [j for j in idx if not used[j] and abs(lam[j] - lam[i]) <= cluster_rtol * max(abs(lam[i]), 1e-300)]
        for j in near:
            used[j] = True
        Vq = V[np.ix_(iq, near)]
        if len(near) > 1:
            Vq = _split_planes(Vq)
        for k, j in enumerate(near):
            mu = (
                complex(lam[j].real, abs(lam[j].imag))
                if abs(lam[j].imag) > 1e-12 * scale
                else complex(lam[j].real, 0.0)
            )
            out.append(_describe(mu, Vq[:, k], False, 1))
    out.sort(key=lambda m: (m.omega_rad_s, m.plane))
    return out


def separation(mode_list, *, min_ratio: float = MIN_SEPARATION, warn: bool = True) -> dict:
    """Frequency ranges per class, the separation ratios, and warnings when too close.

    Returns
    -------
    dict
        ``{"classes": {cls: {"omega_min", "omega_max", "n"}}, "ratios": {"medium-fast/slow",
        "fast/medium-fast", "fast/slow"}, "min_ratio", "warnings": [...]}`` (a ratio is ``None``
        when a class has no non-neutral mode).

    Warns
    -----
    TimeScaleWarning
        For each ratio below ``min_ratio`` (when ``warn``).
    """
    classes = {}
    for c in CLASS_ORDER:
        w = [m.omega_rad_s for m in mode_list if m.cls == c and not m.neutral]
        classes[c] = (
            {"omega_min": float(min(w)), "omega_max": float(max(w)), "n": len(w)}
            if w
            else {"omega_min": None, "omega_max": None, "n": 0}
        )
    ratios, msgs = {}, []
    for lo, hi in (("slow", "medium-fast"), ("medium-fast", "fast"), ("slow", "fast")):
        a, b = classes[lo], classes[hi]
        key = f"{hi}/{lo}"
        if a["n"] == 0 or b["n"] == 0:
            ratios[key] = None
            continue
        r = b["omega_min"] / a["omega_max"]
        ratios[key] = float(r)
        if r < min_ratio:
            what = "out of order" if r < 1 else "too close"
            msgs.append(
                f"time scales {lo} and {hi} {what}: lowest {hi} mode "
                f"{b['omega_min']:.4g} rad/s over highest {lo} mode "
                f"{a['omega_max']:.4g} rad/s = {r:.3g} < {min_ratio:g}"
            )
    if warn:
        for m in msgs:
            warnings.warn(TimeScaleWarning(m), stacklevel=2)
    return {"classes": classes, "ratios": ratios, "min_ratio": float(min_ratio), "warnings": msgs}
