"""Key performance indicators of a run: the hook that KPI sets plug into, and generic measures."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import numpy as np

from . import plugins
from .master import Result
from .outputs import json_safe as _clean  # the one JSON rule: a non-finite number is None

__all__ = ["overshoot", "KpiFunction", "register_kpis", "compute_kpis", "response_time", "peak_abs", "kpi_names",
           "EnvelopeFit", "envelope_rate", "equilibrium", "signal_statistics", "worst_class"]

#: ``fn(result) -> {key: value}``, or ``None`` when the set does not apply to the system (its
#: contract is absent); the fragments of all registered sets are merged into kpis.json.
KpiFunction = Callable[[Result], "Mapping[str, Any] | None"]
_KPIS: dict[str, KpiFunction] = {}


def register_kpis(name: str, fn: KpiFunction) -> None:
    """Register (or replace) the KPI set ``name`` in this process (it wins over an entry point of
    that name; installed packages declare theirs under the entry-point group ``slungload.kpis``)."""
    _KPIS[name] = fn


def _kpi_sets() -> dict[str, KpiFunction]:
    sets = {**plugins.load("slungload.kpis"), **_KPIS}
    return {n: sets[n] for n in sorted(sets)}


def kpi_names() -> list[str]:
    """Names of the KPI sets: registered here or declared by installed packages."""
    return list(_kpi_sets())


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


def _lobes(e: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of each complete run of one sign of ``e`` (the first and last are cut off)."""
    neg = np.signbit(e)
    cuts = np.flatnonzero(neg[1:] != neg[:-1]) + 1
    return [(int(a), int(b)) for a, b in pairwise(cuts)]


def equilibrium(x: np.ndarray) -> float:
    """The value a record settles about: its own equilibrium, estimated from its end.

    When the second half of ``x`` oscillates (three complete half-waves or more about its median),
    the last three extrema ``p1, p2, p3`` give ``(p1 + 2 p2 + p3) / 4``, which cancels a constant
    decay or growth of the amplitude to first order; otherwise the final value.

    Examples
    --------
    >>> t = np.linspace(0.0, 20.0, 2001)
    >>> round(equilibrium(0.19 + 0.1 * np.exp(-0.3 * t) * np.cos(2.7 * t)), 4)
    0.19
    >>> equilibrium(np.array([1.0, 0.5, 0.25]))
    0.25
    """
    if x.size == 0:
        return float("nan")
    half = x[x.size // 2:]
    c0 = float(np.median(half))
    lobes = _lobes(half - c0)
    if len(lobes) < 3:
        return float(x[-1])
    p = [float(half[a + int(np.argmax(np.abs(half[a:b] - c0)))]) for a, b in lobes[-3:]]
    return (p[0] + 2.0 * p[1] + p[2]) / 4.0


@dataclass(frozen=True)
class EnvelopeFit:
    """The fitted exponential rate of a record's envelope about its equilibrium, and its class.

    ``rate`` is in 1/s (negative: the envelope decays; for a linear system it is the real part
    of the slowest mode the record shows), ``stderr`` its standard error from the fit's
    residuals, ``n_points`` the peaks (or samples) fitted over ``window``; ``settled`` says the
    error over the last 10 % of the record is at most 1 % of its largest value. ``klass`` is
    ``stable``, ``marginal``, ``unstable`` or ``undecided`` and ``basis`` says how it was told:
    ``fit`` (a rate told apart from zero), ``settled``, ``rate near zero``, ``floor`` (an
    incoherent envelope after a tenfold decay), ``incoherent``, ``no fit``, ``at rest`` or
    ``non-finite`` (see :func:`envelope_rate`).
    """

    klass: str
    rate: float
    stderr: float
    n_points: int
    oscillating: bool
    settled: bool
    window: tuple[float, float]
    equilibrium: float
    basis: str = "fit"

    def as_dict(self) -> dict[str, Any]:
        return {"class": self.klass, "rate_1_s": self.rate, "stderr_1_s": self.stderr,
                "n_points": self.n_points, "oscillating": self.oscillating, "settled": self.settled,
                "window_s": list(self.window), "equilibrium": self.equilibrium, "basis": self.basis}


#: Worst first: the class of a system is the worst class of its signals.
_CLASS_ORDER = ("unstable", "marginal", "undecided", "stable")


def worst_class(classes: list[str]) -> str:
    """The worst of ``classes`` (``unstable`` > ``marginal`` > ``undecided`` > ``stable``); ``stable`` when empty."""
    return min(classes, key=_CLASS_ORDER.index, default="stable")


def envelope_rate(t: np.ndarray, x: np.ndarray, eq: float | None = None, *, start: float = 0.5,
                  settle: float = 0.01, z: float = 3.0, min_change: float = 0.01,
                  floor: float = 0.1) -> EnvelopeFit:
    """Fit ``|x - eq| ~ A exp(rate t)`` on the envelope of the last part of a record and classify it.

    ``eq`` is the equilibrium (default: :func:`equilibrium`, the record's own). The fit is over the
    window from ``start`` (a fraction of the record) to the end, when the slowest mode dominates:
    on the extrema of the complete half-waves of ``e = x - eq`` (four or more, each above 1e-9 of
    the largest ``|e|``), as half the swing between neighbouring extrema (so an error in ``eq``
    cancels), or, when ``e`` does not oscillate there, on the samples with ``|e|`` above ten times
    its largest value over the last 10 % (a fit kept only when it explains 90 % of the variance of
    ``log |e|``: an exponential approach, not a slow swing cut by the window). Least squares on
    ``log |e|``; ``stderr`` from the residuals.

    The rate is *told apart from zero* when ``|rate| > z stderr``, the amplitude change it implies
    over the fitted span is at least ``min_change`` (``|rate| span >= min_change``) and the fit
    explains half the variance of ``log |e|`` (R² >= 0.5): then ``unstable`` (growing) or ``stable``
    (decaying). Otherwise the record is ``stable`` if it has settled (its error over the last 10 %
    within ``settle`` of its largest ``|e|``); ``marginal`` if the envelope is coherent enough to
    resolve a rate near zero (``z stderr span < min_change``: an undamped swing, a mode too slow
    for the run); and, when the envelope is incoherent (a noise floor, beats), ``stable`` if the
    error shrank to ``floor`` of its largest value, else ``marginal``. ``undecided`` if no rate
    could be fitted (too few half-waves and no exponential approach) and the record has not
    settled. A record that never leaves its equilibrium is ``stable``; a non-finite one
    ``undecided``.

    Examples
    --------
    >>> t = np.linspace(0.0, 20.0, 1001)
    >>> f = envelope_rate(t, 0.1 * np.exp(-0.3 * t) * np.cos(2.7 * t))
    >>> f.klass, round(f.rate, 3)
    ('stable', -0.3)
    >>> envelope_rate(t, 0.1 * np.exp(0.2 * t) * np.cos(2.7 * t)).klass
    'unstable'
    >>> envelope_rate(t, 0.1 * np.cos(2.7 * t)).klass
    'marginal'
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    nan = float("nan")
    if x.size < 3 or not np.all(np.isfinite(x)):
        return EnvelopeFit("undecided", nan, nan, 0, False, False, (nan, nan), nan, "non-finite")
    c = equilibrium(x) if eq is None else float(eq)
    e = x - c
    mag = np.abs(e)
    amp = float(mag.max())
    tail = max(1, mag.size // 10)
    t_start = float(t[0] + start * (t[-1] - t[0]))
    if amp <= 1e-12 * max(1.0, float(np.abs(x).max())):
        return EnvelopeFit("stable", nan, nan, 0, False, True, (t_start, float(t[-1])), c, "at rest")
    tail_amp = float(mag[-tail:].max())
    settled = tail_amp <= settle * amp
    w = int(np.searchsorted(t, t_start))
    ew, tw = e[w:], t[w:]
    peaks = [lo + int(np.argmax(np.abs(ew[lo:hi]))) for lo, hi in _lobes(ew)]
    peaks = [i for i in peaks if abs(ew[i]) > 1e-9 * amp]
    oscillating = len(peaks) >= 4
    if oscillating:  # half the swing between neighbouring extrema: free of an error in ``eq``
        pk = np.asarray(peaks)
        tt = 0.5 * (tw[pk[:-1]] + tw[pk[1:]])
        yy = 0.5 * np.abs(ew[pk[1:]] - ew[pk[:-1]])
    else:
        aw = np.abs(ew)
        keep = aw > 10.0 * tail_amp
        tt, yy = tw[keep], aw[keep]
    window = (float(tw[0]), float(tw[-1])) if tw.size else (t_start, t_start)
    if tt.size < 3:
        return EnvelopeFit("stable" if settled else "undecided", nan, nan, int(tt.size), oscillating,
                           settled, window, c, "settled" if settled else "no fit")
    ly = np.log(yy)
    tm = tt - tt.mean()
    sxx = float(tm @ tm)
    rate = float(tm @ (ly - ly.mean()) / sxx)
    resid = ly - ly.mean() - rate * tm
    stderr = float(np.sqrt(max(float(resid @ resid), 0.0) / (tt.size - 2) / sxx)) if tt.size > 2 else nan
    span = float(tt[-1] - tt[0])
    dev = ly - ly.mean()
    ss_res, ss_tot = float(resid @ resid), float(dev @ dev)
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
    if not oscillating and r2 < 0.9:  # not an exponential approach
        return EnvelopeFit("stable" if settled else "undecided", nan, nan, int(tt.size), False, settled,
                           window, c, "settled" if settled else "no fit")
    if abs(rate) > z * stderr and abs(rate) * span >= min_change and r2 >= 0.5:
        klass, basis = ("unstable" if rate > 0 else "stable"), "fit"
    elif settled:
        klass, basis = "stable", "settled"
    elif z * stderr * span < min_change:  # a coherent envelope whose rate is resolved as ~0
        klass, basis = "marginal", "rate near zero"
    elif tail_amp <= floor * amp:  # an incoherent envelope (noise, beats) after a tenfold decay
        klass, basis = "stable", "floor"
    else:
        klass, basis = "marginal", "incoherent"
    return EnvelopeFit(klass, rate, stderr, int(tt.size), oscillating, settled, window, c, basis)


def signal_statistics(result: Result, names: list[str] | None = None) -> dict[str, dict[str, float]]:
    """``{signal: {min, max, mean, final, rms}}`` over the record, for ``names`` (default: every signal).

    Examples
    --------
    >>> r = Result(["b.y"], np.array([0.0, 1.0]), np.array([[1.0], [3.0]]))
    >>> signal_statistics(r)["b.y"]["rms"] == float(np.sqrt(5.0))
    True
    """
    out = {}
    for n in result.names if names is None else names:
        x = result[n]
        if x.size == 0:
            out[n] = {k: float("nan") for k in ("min", "max", "mean", "final", "rms")}
            continue
        out[n] = {"min": float(np.min(x)), "max": float(np.max(x)), "mean": float(np.mean(x)),
                  "final": float(x[-1]), "rms": float(np.sqrt(np.mean(np.square(x))))}
    return out


def compute_kpis(result: Result) -> dict[str, Any]:
    """Merge the fragments of every registered KPI set that applies, with the run's status first.

    A set that does not apply to the system (it returns ``None``: its contract is absent) adds
    nothing; when no set applies, ``signals`` holds :func:`signal_statistics` of every recorded
    block output. Blocks that failed as observers are listed under ``failed_blocks``. A run ended
    by a block's request has ``status: terminated`` and ``terminated: {block, time, detail}``.
    Non-finite numbers become ``null`` so the JSON is strict; the same record gives the same dict.
    """
    out: dict[str, Any] = {"status": result.status, "error": result.error}
    if result.terminated is not None:
        out["terminated"] = _clean(dict(result.terminated))
    if result.failed_blocks:
        out["failed_blocks"] = [dict(f) for f in result.failed_blocks]
    applied = 0
    for fn in _kpi_sets().values():
        frag = fn(result)
        if frag is None:
            continue
        applied += 1
        out.update(_clean(dict(frag)))
    if not applied:
        out["signals"] = _clean(signal_statistics(result, result.outputs))
    return out
