"""The crane KPIs: a run of a system that holds our plant (``plant.q[1..7]``), joint by joint.

Declared to the engine as the KPI set ``slungload`` (entry-point group ``slungload.kpis``); a
system without our plant gets none of them (:func:`plant_kpis` returns ``None``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.observe.kpi import envelope_rate, equilibrium, overshoot, peak_abs, response_time, worst_class
from fmus.plant.contract import N_Q

__all__ = ["PLANT_CONTRACT", "plant_kpis", "plant_signals"]


#: The outputs by which a system is recognized as holding our plant (its contract, docs/contracts.md).
PLANT_CONTRACT = ("plant.q", N_Q)


#: What :func:`plant_kpis` reads, at every macro step (``cosim.observe.kpi.FullRate``).
_SIGNALS = ("plant.q", "actuator.E_metric", "actuator.F_motor", "actuator.saturated")


def plant_signals(names: list[str]) -> list[str] | None:
    """The signals :func:`plant_kpis` needs of a system with these signal names (``None``: it lacks our plant).

    Examples
    --------
    >>> plant_signals([f"plant.q[{i}]" for i in range(1, 8)] + ["actuator.E_metric", "other.x"])
    ['plant.q', 'actuator.E_metric', 'actuator.F_motor', 'actuator.saturated']
    >>> plant_signals(["other.x"]) is None
    True
    """
    name, n = PLANT_CONTRACT
    if not all(f"{name}[{i}]" in names for i in range(1, n + 1)):
        return None
    return list(_SIGNALS)


def plant_kpis(result: Any) -> dict[str, Any] | None:
    """KPIs of the slung-load system, or ``None`` when the system lacks our plant's ``q[1..7]``.

    Every joint's error is taken about the run's own equilibrium ``q_i,eq``
    (:func:`cosim.observe.kpi.equilibrium`: from the last three extrema, or the final value), so a
    non-zero reference (Fig 7) or a wind (Figs 9, 11) is no special case.

    - ``equilibrium_rad.qi``: that ``q_i,eq``.
    - ``response_time_s.qi``: earliest time after which ``|q_i - q_i,eq|`` stays within 1 % of its
      largest value over the run; ``null`` when not settled by the end.
    - ``peak_rad.qi``: the paper's "absolute maximum overshoot during the transient": the largest
      ``|q_i - q_i,eq|`` after it first changes sign (the largest when it starts at zero).
    - ``max_abs_rad.qi``: the largest ``|q_i|`` over the run, initial value included.
    - ``stability``: ``stable``, ``marginal``, ``unstable`` or ``undecided``, the worst over the
      joints of :func:`cosim.observe.kpi.envelope_rate` (the fitted exponential rate of the error's
      envelope over the second half of the run); ``undecided`` when the run did not complete.
      ``stability_fit`` holds each joint's fit (``joints``) and the rate of the slowest mode:
      ``rate_1_s``, ``stderr_1_s`` of the ``joint`` that measures it best among those of that
      class told by their rate (basis ``fit`` or ``rate near zero``), measured to 10 % and agreeing
      within three standard errors with the largest rate (else the one with the smallest
      ``stderr_1_s``); ``null`` when no joint's rate told the class.
    - ``stable``: ``true`` when ``stability`` is ``stable``, ``false`` when ``unstable``, ``null``
      when it cannot be told (``marginal``, ``undecided``).
    - ``energy_metric``: final ``actuator.E_metric``; ``max_motor_force_N``: peak
      ``|actuator.F_motor|``; ``saturated_fraction``: share of macro steps with ``actuator.saturated``
      set. ``null`` when the system has no actuator.

    The engine hands this set its signals (:func:`plant_signals`) at every macro step, so none of
    these depends on the logging rate.
    """
    name, n = PLANT_CONTRACT
    if name not in result or result[name].ndim != 2 or result[name].shape[1] != n:
        return None
    out: dict[str, Any] = {"response_time_s": {}, "peak_rad": {}, "max_abs_rad": {}, "equilibrium_rad": {}}
    q = result[name]
    t = result.time
    fits = {}
    for i in range(q.shape[1]):
        key = f"q{i + 1}"
        x = q[:, i]
        out["max_abs_rad"][key] = peak_abs(x)
        eq = equilibrium(x)
        e = x - eq
        amp = peak_abs(e)
        out["equilibrium_rad"][key] = eq
        out["peak_rad"][key] = overshoot(e)
        out["response_time_s"][key] = response_time(t, e, 0.01 * amp) if amp > 0 else (float(t[0]) if t.size else None)
        fits[key] = envelope_rate(t, x, eq)
    if result.status != "ok" or t.size == 0:
        klass = "undecided"
    else:
        klass = worst_class([f.klass for f in fits.values()])
    rated = {k: f for k, f in fits.items() if f.klass == klass and f.basis in ("fit", "rate near zero")}
    precise = {k: f for k, f in rated.items() if f.stderr <= 0.1 * abs(f.rate)}
    if precise:  # the slowest mode, measured to 10 %: of the joints that agree with the
        # largest rate within their errors, the one that measures it best
        top = max(precise.values(), key=lambda f: f.rate)
        agree = {k: f for k, f in precise.items() if f.rate >= top.rate - 3.0 * (f.stderr + top.stderr)}
        joint: str | None = min(agree, key=lambda k: agree[k].stderr)
    else:
        joint = min(rated, key=lambda k: rated[k].stderr) if rated else None
    out["stability"] = klass
    out["stable"] = True if klass == "stable" else False if klass == "unstable" else None
    out["stability_fit"] = {
        "joint": joint,
        "rate_1_s": rated[joint].rate if joint else None,
        "stderr_1_s": rated[joint].stderr if joint else None,
        "joints": {k: f.as_dict() for k, f in fits.items()},
    }
    out["energy_metric"] = float(np.ravel(result["actuator.E_metric"])[-1]) if "actuator.E_metric" in result else None
    out["max_motor_force_N"] = peak_abs(result["actuator.F_motor"]) if "actuator.F_motor" in result else None
    out["saturated_fraction"] = (
        float(np.mean(result["actuator.saturated"] > 0.5)) if "actuator.saturated" in result else None
    )
    return out


plant_kpis.signals = plant_signals  # type: ignore[attr-defined]  # the KPI set's declared signals (cosim.observe.kpi)
