"""Scenario expectations (``expect:``): checks of recorded signals and KPIs after a run."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .master import Result

__all__ = ["Outcome", "evaluate", "statistic"]

_OPS = {"lt": (np.less, "<"), "le": (np.less_equal, "<="), "gt": (np.greater, ">"), "ge": (np.greater_equal, ">=")}


@dataclass(frozen=True)
class Outcome:
    """One expectation: whether it held, and a sentence that says what was measured."""

    passed: bool
    text: str


def statistic(stat: str, x: np.ndarray) -> float:
    """``abs_max``, ``max``, ``min``, ``final``, ``abs_final``, ``mean`` or ``rms`` of ``x`` (all elements).

    Examples
    --------
    >>> statistic("abs_max", np.array([[1.0, -3.0], [2.0, 0.5]]))
    3.0
    """
    if x.size == 0:
        return float("nan")
    if stat == "abs_max":
        return float(np.max(np.abs(x)))
    if stat == "max":
        return float(np.max(x))
    if stat == "min":
        return float(np.min(x))
    if stat == "final":
        return float(np.max(np.atleast_1d(x[-1])))
    if stat == "abs_final":
        return float(np.max(np.abs(np.atleast_1d(x[-1]))))
    if stat == "mean":
        return float(np.mean(x))
    if stat == "rms":
        return float(np.sqrt(np.mean(np.square(x))))
    raise ValueError(f"unknown statistic '{stat}'")


def _kpi(kpis: Mapping[str, Any], path: str) -> Any:
    node: Any = kpis
    for part in path.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise KeyError(path)
        node = node[part]
    return node


def evaluate(expectations: Iterable[Mapping[str, Any]], result: Result, kpis: Mapping[str, Any]) -> list[Outcome]:
    """Check each expectation against the record and the KPIs.

    An expectation names a ``signal`` (with ``stat``, default ``abs_max``, over the window
    ``after <= t <= before``) or a ``kpi`` (dotted path into kpis.json), and bounds it with
    ``lt``/``le``/``gt``/``ge``, or ``eq`` (with ``tol``). A missing signal or KPI, or a ``null``
    KPI (for example a response that never settled), fails.
    """
    outcomes = []
    for exp in expectations:
        if "signal" in exp:
            name = exp["signal"]
            stat = exp.get("stat", "abs_max")
            lo, hi = exp.get("after", -np.inf), exp.get("before", np.inf)
            window = f" for {lo} <= t <= {hi}" if "after" in exp or "before" in exp else ""
            label = f"{stat}({name}){window}"
            if name not in result:
                outcomes.append(Outcome(False, f"{label}: no such signal in the record"))
                continue
            mask = (result.time >= lo - 1e-12) & (result.time <= hi + 1e-12)
            value: Any = statistic(stat, result[name][mask])
        else:
            label = f"kpi {exp['kpi']}"
            try:
                value = _kpi(kpis, exp["kpi"])
            except KeyError:
                outcomes.append(Outcome(False, f"{label}: no such KPI"))
                continue
        outcomes.append(_compare(label, value, exp))
    return outcomes


def _compare(label: str, value: Any, exp: Mapping[str, Any]) -> Outcome:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return Outcome(False, f"{label} = {value}: not available")
    checks = []
    ok = True
    for key, (fn, sym) in _OPS.items():
        if key in exp:
            good = bool(fn(value, exp[key]))
            ok &= good
            checks.append(f"{sym} {exp[key]}")
    if "eq" in exp:
        good = bool(value == exp["eq"]) if isinstance(exp["eq"], bool) else abs(float(value) - exp["eq"]) <= exp.get("tol", 0.0)
        ok &= good
        checks.append(f"== {exp['eq']}" + (f" ± {exp['tol']}" if "tol" in exp else ""))
    shown = f"{value:.6g}" if isinstance(value, float) else repr(value)
    return Outcome(ok, f"{label} = {shown} (expected {' and '.join(checks)}){'' if ok else ': FAILED'}")
