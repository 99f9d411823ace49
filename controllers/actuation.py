"""The platform's actuation as a design input: allocation (eq 8), motor limits, feasible wrenches.

The wrench ``u = A_p F`` of six unidirectional motors ``0 <= F_i <= F_max`` (eq 7) fills a
zonotope; :func:`wrench_polytope` gives it as half-spaces ``H u <= h`` so that a design can keep
its commanded wrench inside (the LQR does) and a test can check a wrench is realizable without
running an allocator.  A failed motor is a motor with ``F_max = 0``.
"""

from __future__ import annotations

import numpy as np

from fmus.actuator.contract import A_PLANAR6

__all__ = ["PLANAR_ALLOCATION", "MOTOR_FORCE_MAX", "wrench_polytope", "wrench_margin", "max_wrench_box"]

#: A_p of eq 8 (rows F_x, F_y, tau_z; columns motors 1..6), the actuator FMU's default.
PLANAR_ALLOCATION = np.array(A_PLANAR6)
#: Thrust of one motor at full throttle, N (VI: 20 N per unit).
MOTOR_FORCE_MAX = 20.0


def wrench_polytope(A=PLANAR_ALLOCATION, f_max=MOTOR_FORCE_MAX, f_min=0.0):
    """Half-spaces ``(H, h)`` of the realizable wrenches ``{A F : f_min <= F <= f_max}``.

    ``A`` is 3 x n; ``f_max``, ``f_min`` scalars or one value per motor.  The facets of a 3-D
    zonotope are normal to the cross products of pairs of its generators; the support in
    direction ``n`` is ``sum_i max(n.a_i f_max_i, n.a_i f_min_i)``.  Rows of ``H`` are unit
    normals.

    Examples
    --------
    >>> H, h = wrench_polytope()
    >>> bool(np.all(H @ [40.0, 0.0, 0.0] <= h + 1e-9)), bool(np.all(H @ [41.0, 0.0, 0.0] <= h))
    (True, False)
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[1]
    hi = np.broadcast_to(np.asarray(f_max, dtype=float), (n,))
    lo = np.broadcast_to(np.asarray(f_min, dtype=float), (n,))
    gens = A[:, hi > lo]
    normals = []
    for i in range(gens.shape[1]):
        for j in range(i + 1, gens.shape[1]):
            c = np.cross(gens[:, i], gens[:, j])
            norm = np.linalg.norm(c)
            if norm > 1e-12:
                normals += [c / norm, -c / norm]
    H = np.array(normals)
    # de-duplicate parallel normals (coplanar generators)
    keep = []
    for k, nk in enumerate(H):
        if all(np.abs(nk - H[j]).max() > 1e-9 for j in keep):
            keep.append(k)
    H = H[keep]
    proj = H @ A
    h = np.sum(np.maximum(proj * hi, proj * lo), axis=1)
    return H, h


def wrench_margin(u, H, h) -> float:
    """``min_j (h_j - H_j u)``: positive inside the realizable set, negative outside (N).

    Examples
    --------
    >>> H, h = wrench_polytope()
    >>> wrench_margin([0.0, 0.0, 0.0], H, h) > 0, wrench_margin([50.0, 0.0, 0.0], H, h) < 0
    (True, True)
    """
    return float(np.min(h - H @ np.asarray(u, dtype=float)))


def max_wrench_box(H, h) -> np.ndarray:
    """Half-widths of the largest origin-centred box, same aspect per axis as the extremes
    ``max |u_k|`` alone, that fits in the polytope: a scale for input weights.

    Examples
    --------
    >>> max_wrench_box(*wrench_polytope()).round(2).tolist()
    [20.0, 17.2, 12.0]
    """
    # extreme of each component alone: max u_k s.t. H u <= h (both signs), by a tiny LP
    from scipy.optimize import linprog

    ext = np.zeros(3)
    for k in range(3):
        vals = []
        for sgn in (1.0, -1.0):
            c = np.zeros(3)
            c[k] = -sgn
            res = linprog(c, A_ub=H, b_ub=h, bounds=[(None, None)] * 3)
            vals.append(-res.fun)
        ext[k] = min(vals)
    # shrink the box [-ext, ext] until all 8 corners are inside
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    scale = min(1.0, float(np.min(h[:, None] / np.maximum(H @ (corners * ext).T, 1e-300))))
    return ext * scale
