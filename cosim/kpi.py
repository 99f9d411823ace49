"""Key performance indicators of a run: the hook that KPI sets plug into, and generic measures."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .master import Result

__all__ = ["overshoot", "KpiFunction", "register_kpis", "compute_kpis", "response_time", "peak_abs", "kpi_names"]

#: ``fn(result) -> {key: value}``; the fragments of all registered sets are merged into kpis.json.
KpiFunction = Callable[[Result], Mapping[str, Any]]
_KPIS: dict[str, KpiFunction] = {}


def register_kpis(name: str, fn: KpiFunction) -> None:
    """Register (or replace) the KPI set ``name``; a later controllers module may redefine them."""
    _KPIS[name] = fn


def kpi_names() -> list[str]:
    """Names of the registered KPI sets."""
    return sorted(_KPIS)


def peak_abs(x: np.ndarray) -> float:
    """Largest absolute value (``nan`` for an empty series)."""
    return float(np.max(np.abs(x))) if x.size else float("nan")


def overshoot(x: np.ndarray) -> float:
    """Largest ``|x|`` after ``x`` first crosses zero (its overshoot past the equilibrium).

    A series that starts at zero has no initial excursion to overshoot from: its largest ``|x|``
    is returned.  A series that never crosses zero has no overshoot (0).

    Examples
    --------
    >>> overshoot(np.array([0.1, 0.05, -0.04, 0.01]))
    0.04
    >>> overshoot(np.array([0.1, 0.05, 0.01]))
    0.0
    >>> overshoot(np.array([0.0, 0.02, -0.03]))
    0.03
    """
    if x.size == 0:
        return float("nan")
    if x[0] == 0.0:
        return peak_abs(x)
    crossed = np.flatnonzero(np.sign(x) != np.sign(x[0]))
    return peak_abs(x[crossed[0]:]) if crossed.size else 0.0


def response_time(t: np.ndarray, x: np.ndarray, band: float) -> float | None:
    """Earliest time after which ``|x|`` stays within ``band`` (about the zero equilibrium).

    Returns ``t[0]`` when ``x`` never leaves the band and ``None`` when it has not settled by the
    end of the record.

    Examples
    --------
    >>> t = np.linspace(0.0, 4.0, 5)
    >>> response_time(t, np.array([1.0, 0.5, 0.005, 0.001, 0.0]), 0.01)
    2.0
    >>> response_time(t, np.array([1.0, 0.5, 0.005, 0.5, 0.0]), 0.01) is None
    False
    >>> response_time(t, np.ones(5), 0.01) is None
    True
    """
    outside = np.flatnonzero(np.abs(x) > band)
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last == len(t) - 1:
        return None
    return float(t[last + 1])


def _clean(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def compute_kpis(result: Result) -> dict[str, Any]:
    """Merge the fragments of every registered KPI set, with the run's status first.

    A run ended by a block's request has ``status: terminated`` and ``terminated: {block, time,
    detail}``.

    Non-finite numbers become ``null`` so the JSON is strict; the same record gives the same dict.
    """
    out: dict[str, Any] = {"status": result.status, "error": result.error}
    if result.terminated is not None:
        out["terminated"] = _clean(dict(result.terminated))
    for name in sorted(_KPIS):
        out.update(_clean(dict(_KPIS[name](result))))
    return out
