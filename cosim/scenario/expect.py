"""Scenario expectations (``expect:``): checks of recorded signals and KPIs after a run."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cosim.master import Result

__all__ = ["Outcome", "Runner", "compared_files", "evaluate", "statistic"]

#: ``runner(path) -> (result, kpis)``: runs another scenario for a ``compare:`` expectation.
Runner = Callable[[Path], "tuple[Result, Mapping[str, Any]]"]

_OPS = {"lt": (np.less, "<"), "le": (np.less_equal, "<="), "gt": (np.greater, ">"), "ge": (np.greater_equal, ">=")}


@dataclass(frozen=True)
class Outcome:
    """One expectation: whether it held, and a sentence that says what was measured."""

    passed: bool
    text: str


def statistic(stat: str, x: np.ndarray) -> float:
    """``abs_max``, ``max``, ``min``, ``range`` (max - min), ``final``, ``abs_final``, ``mean`` or
    ``rms`` of ``x`` (all elements).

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
    if stat == "range":
        return float(np.max(x) - np.min(x))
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


def compared_files(expectations: Iterable[Mapping[str, Any]], folder: Path) -> list[Path]:
    """The scenario files the ``compare:`` expectations name, resolved against ``folder``."""
    return sorted({(folder / e["compare"]).resolve() for e in expectations if "compare" in e})


def _measure(exp: Mapping[str, Any], result: Result, kpis: Mapping[str, Any]) -> tuple[str, Any]:
    """The expectation's label and the value it bounds (an error sentence instead when missing)."""
    if "signal" in exp:
        name = exp["signal"]
        stat = exp.get("stat", "abs_max")
        lo, hi = exp.get("after", -np.inf), exp.get("before", np.inf)
        window = f" for {lo} <= t <= {hi}" if "after" in exp or "before" in exp else ""
        label = f"{stat}({name}){window}"
        if name not in result:
            return label, _Missing("no such signal in the record")
        mask = (result.time >= lo - 1e-12) & (result.time <= hi + 1e-12)
        return label, statistic(stat, result[name][mask])
    label = f"kpi {exp['kpi']}"
    try:
        return label, _kpi(kpis, exp["kpi"])
    except KeyError:
        return label, _Missing("no such KPI")


@dataclass(frozen=True)
class _Missing:
    why: str


def evaluate(
    expectations: Iterable[Mapping[str, Any]],
    result: Result,
    kpis: Mapping[str, Any],
    runner: Runner | None = None,
    folder: Path | None = None,
) -> list[Outcome]:
    """Check each expectation against the record and the KPIs.

    An expectation names a ``signal`` (with ``stat``, default ``abs_max``, over the window
    ``after <= t <= before``) or a ``kpi`` (dotted path into kpis.json), and bounds it with
    ``lt``/``le``/``gt``/``ge``, or ``eq`` (with ``tol``; a string or boolean compares exactly).
    A missing signal or KPI, or a ``null`` KPI (for example a response that never settled), fails.

    With ``compare: FILE`` (a scenario file, relative to ``folder``) the same quantity is measured
    on that scenario's run (``runner(path)``, once per file) and the bounds apply to the ratio
    ours / theirs.
    """
    outcomes = []
    others: dict[Path, tuple[Result, Mapping[str, Any]] | str] = {}
    for exp in expectations:
        label, value = _measure(exp, result, kpis)
        if isinstance(value, _Missing):
            outcomes.append(Outcome(False, f"{label}: {value.why}"))
            continue
        if "compare" in exp:
            path = (Path(folder or ".") / exp["compare"]).resolve()
            if path not in others:
                if runner is None:
                    others[path] = "no runner to run it"
                elif not path.is_file():
                    others[path] = "no such scenario file"
                else:
                    others[path] = runner(path)
            other = others[path]
            if isinstance(other, str):
                outcomes.append(Outcome(False, f"{label} compared with {exp['compare']}: {other}"))
                continue
            _, theirs = _measure(exp, *other)
            if isinstance(theirs, _Missing) or theirs is None or not isinstance(value, (int, float)):
                why = theirs.why if isinstance(theirs, _Missing) else "not a number"
                outcomes.append(Outcome(False, f"{label} compared with {exp['compare']}: {why}"))
                continue
            if theirs == 0:
                outcomes.append(Outcome(False, f"{label} compared with {exp['compare']}: theirs is 0"))
                continue
            label = f"{label} / the same in {exp['compare']} ({float(value):.6g} / {float(theirs):.6g})"
            value = float(value) / float(theirs)
        outcomes.append(_compare(label, value, exp))
    return outcomes


def _compare(label: str, value: Any, exp: Mapping[str, Any]) -> Outcome:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return Outcome(False, f"{label} = {value}: not available")
    shown = f"{value:.6g}" if isinstance(value, float) else repr(value)
    number = isinstance(value, (int, float, np.number)) and not isinstance(value, (bool, np.bool_))
    if not number and any(k in exp for k in _OPS):
        return Outcome(False, f"{label} = {shown}: not a number to bound")
    checks = []
    ok = True
    for key, (fn, sym) in _OPS.items():
        if key in exp:
            good = bool(fn(value, exp[key]))
            ok &= good
            checks.append(f"{sym} {exp[key]}")
    if "eq" in exp:
        want = exp["eq"]
        if isinstance(want, (bool, str)) or not number:
            good = type(value) is type(want) and value == want
        else:
            good = abs(float(value) - want) <= exp.get("tol", 0.0)
        ok &= good
        tol = f" ± {exp['tol']}" if "tol" in exp else ""
        checks.append(f"== {want!r}" if isinstance(want, str) else f"== {want}" + tol)
    return Outcome(ok, f"{label} = {shown} (expected {' and '.join(checks)}){'' if ok else ': FAILED'}")
