"""Parameter sweeps: open-loop modes against L1, L3, hook mass; closed-loop eigenvalues (Fig 15).

The closed-loop sweeps change the *plant* only; the controller keeps its nominal model (1.4 kg
load, no hook, as built), exactly the robustness question of Section V.E.  A mass sweep keeps the
zero equilibrium (the laws command no wrench at rest), so the controller is linearized once; a
wind sweep moves the equilibrium (:func:`~slungload.analysis.equilibrium.closed_loop_equilibrium`)
and relinearizes both sides there.  The largest stable value is bracketed on the grid and then
bisected on ``max Re(lambda) = 0`` to ``rtol``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .closed_loop import close_loop, closed_loop_eigenvalues, dominant, linearize_controller
from .equilibrium import closed_loop_equilibrium
from .exact import exact_linearization
from .modes import modes, separation

__all__ = ["open_loop_sweep", "closed_loop_sweep", "wind_sweep", "largest_stable"]


def _twin(params: Mapping | None, name: str, value: float):
    from fmus.plant.twin import PlantTwin

    p = dict(params or {})
    p[name] = float(value)
    return PlantTwin(p)


def open_loop_sweep(name: str, values: Sequence[float], params: Mapping | None = None) -> dict:
    """Modes at rest of the plant with parameter ``name`` at each of ``values``.

    Returns
    -------
    dict
        ``{"parameter", "values", "points": [{"value", "modes": [...], "separation": {...}}]}``
        (modes as in :meth:`~slungload.analysis.modes.Mode.as_dict`, without shapes).
    """
    points = []
    for v in values:
        ms = modes(exact_linearization(_twin(params, name, v)))
        sep = separation(ms, warn=False)
        swing = sorted({round(m.omega_rad_s, 9) for m in ms if not m.neutral})
        points.append(
            {
                "value": float(v),
                "modes": [
                    {k: d[k] for k in ("omega_rad_s", "zeta", "class", "dominant_joints", "plane", "neutral")}
                    for d in (m.as_dict() for m in ms)
                ],
                "separation": {
                    "classes": sep["classes"],
                    "ratios": sep["ratios"],
                    "warnings": sep["warnings"],
                    "ordered_ratios": [b / a for a, b in zip(swing, swing[1:])],
                },
            }
        )
    return {"parameter": name, "values": [float(v) for v in values], "points": points}


def largest_stable(max_re: Callable[[float], float], values: Sequence[float], *, rtol: float = 1e-4) -> dict:
    """The largest value before ``max_re`` first turns non-negative along ``values``.

    Returns ``{"limit": v or None, "bracket": [stable, unstable] or None, "stable_to_end"}``;
    ``limit`` is the bisected boundary (``None`` if the first value is already unstable).
    """
    vals = [float(v) for v in values]
    res = [max_re(v) for v in vals]
    for i, r in enumerate(res):
        if r >= 0:
            if i == 0:
                return {"limit": None, "bracket": None, "stable_to_end": False}
            lo, hi = vals[i - 1], vals[i]
            while hi - lo > rtol * hi:
                mid = 0.5 * (lo + hi)
                if max_re(mid) < 0:
                    lo = mid
                else:
                    hi = mid
            return {"limit": lo, "bracket": [vals[i - 1], vals[i]], "stable_to_end": False}
    return {"limit": vals[-1], "bracket": None, "stable_to_end": True}


def _eig_rows(lam, limit: int | None = None):
    rows = [{"re": float(e.real), "im": float(e.imag)} for e in lam if e.imag >= 0]
    return rows if limit is None else rows[:limit]


def closed_loop_sweep(
    ctrl,
    name: str,
    values: Sequence[float],
    params: Mapping | None = None,
    *,
    n_eig: int | None = None,
    tau_motor: float = 0.0,
) -> dict:
    """Closed-loop eigenvalues at rest as the plant's parameter ``name`` takes ``values``.

    Returns
    -------
    dict
        ``{"parameter", "values", "points": [{"value", "max_re", "dominant", "eigenvalues"}],
        "largest_stable": largest_stable(...)}``; ``eigenvalues`` sorted least stable first,
        ``Im >= 0`` only (the ``n_eig`` first when given).

    Examples
    --------
    >>> from controllers import build_controller
    >>> s = closed_loop_sweep(build_controller("sim-fl"), "m_load", [1.4, 14.0])
    >>> [round(p["max_re"], 3) for p in s["points"]]
    [-0.337, -0.339]
    """
    K = linearize_controller(ctrl)

    def loop(v):
        return close_loop(exact_linearization(_twin(params, name, v)), K, tau_motor=tau_motor)

    points = []
    for v in values:
        cl = loop(v)
        lam = closed_loop_eigenvalues(cl)
        points.append(
            {
                "value": float(v),
                "max_re": float(lam.real.max()),
                "dominant": dominant(cl).as_dict(),
                "eigenvalues": _eig_rows(lam, n_eig),
            }
        )

    def max_re(v):
        return float(np.linalg.eigvals(loop(v).A).real.max())

    lim = largest_stable(max_re, values)
    if lim["bracket"] is not None:
        # the mode that crosses, just past the limit
        crossing = max(modes(loop(lim["limit"] * (1 + 1e-3))), key=lambda m: m.eigenvalue.real)
        lim["crossing_mode"] = {
            k: crossing.as_dict()[k] for k in ("re", "im", "omega_rad_s", "class", "dominant_joints", "plane")
        }
    return {"parameter": name, "values": [float(v) for v in values], "points": points, "largest_stable": lim}


def wind_sweep(
    ctrl,
    values: Sequence[float],
    direction=(1.0, 1.0, 0.0),
    *,
    body: str = "platform",
    params: Mapping | None = None,
    n_eig: int | None = None,
) -> dict:
    """Closed-loop equilibrium and eigenvalues under a constant wind ``value * direction`` (N).

    Fig 9 puts the same force on the platform along x and y (``direction = (1, 1, 0)``).  Each
    point reports the equilibrium's joint angles and wrench, its eigenvalues, and the wrench's
    margin to the realizable set of the planar platform (six 20 N motors; negative: the motors
    cannot hold it).
    """
    from controllers.actuation import wrench_margin, wrench_polytope
    from fmus.plant.twin import PlantTwin

    if body not in ("platform", "load"):
        raise ValueError(f"body must be 'platform' or 'load', got {body!r}")
    tw = PlantTwin(dict(params or {}))
    H, h = wrench_polytope()
    d = np.asarray(direction, dtype=float)
    key = "F_wind_platform" if body == "platform" else "F_wind_load"

    def point(v):
        op, z = closed_loop_equilibrium(tw, ctrl, **{key: v * d})
        cl = close_loop(exact_linearization(tw, op), linearize_controller(ctrl, op.q, z))
        return op, z, cl

    points = []
    for v in values:
        op, z, cl = point(v)
        lam = closed_loop_eigenvalues(cl)
        points.append(
            {
                "value": float(v),
                "q_rad": [float(x) for x in op.q],
                "u": [float(x) for x in op.u],
                "z": None if z is None else [float(x) for x in z],
                "wrench_margin_N": wrench_margin(op.u, H, h),
                "max_re": float(lam.real.max()),
                "eigenvalues": _eig_rows(lam, n_eig),
            }
        )

    def max_re(v):
        return float(np.linalg.eigvals(point(v)[2].A).real.max())

    def realizable(v):
        return -wrench_margin(closed_loop_equilibrium(tw, ctrl, **{key: v * d})[0].u, H, h)

    return {
        "parameter": f"{key} magnitude",
        "direction": d.tolist(),
        "values": [float(v) for v in values],
        "points": points,
        "largest_stable": largest_stable(max_re, values),
        "largest_realizable": largest_stable(realizable, values),
    }
