"""PNG plots of a run in physical terms: sway, joints, wrench and motors against their limits, events (matplotlib, Agg).

A run of our plant (``plant.q[1..7]``) gets, on one time axis: each cable's angle from the
vertical (deg) and the hook's, platform's and load's horizontal offsets (m, from the model's
kinematics with the run's cable lengths), the joint angles with what each joint is and its
response time and 1 % band, the estimate against the truth when the estimator is in the loop,
the commanded and realized wrench, and the motor forces against the motor limit ``F_max`` with
the saturated records shaded. A system without our plant gets its own signals, one panel per
port of each block (at most :data:`MAX_PANELS`). A scenario's ``plots:`` key chooses the panels
(a list of signals, one panel per block and port, or ``{panel title: [signals]}``); with our
plant in the system the sway panels come first. Every panel marks the scenario's events and
the starts of its disturbances.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

__all__ = ["plot_run", "panels_of", "Panel", "body_offsets", "JOINTS", "MAX_PANELS"]

#: What each joint is (fmus/plant/model.py): ``R1 = Rx(q1) Ry(q2) Rz(q3)``, ``R2 = R1 Rx(q4) Ry(q5)``,
#: ``R3 = R2 Rx(q6) Ry(q7)``.
JOINTS = (
    "q1 cable 1 about x",
    "q2 cable 1 about y",
    "q3 platform yaw",
    "q4 cable 2 about x (rel. cable 1)",
    "q5 cable 2 about y (rel. cable 1)",
    "q6 cable 3 about x (rel. platform)",
    "q7 cable 3 about y (rel. platform)",
)
_JOINT_PANELS = (
    ("slow: cable 1 and the platform's yaw", (0, 1, 2)),
    ("fast: cable 2 (hook to platform)", (3, 4)),
    ("medium-fast: cable 3 (platform to load)", (5, 6)),
)
#: At most this many panels of a system's own signals (without ``plots:``): a vendor system with
#: hundreds of outputs still gives a picture one can read; the title says what was left out.
MAX_PANELS = 6
_BODIES = (
    ("hook", "hook from below the suspension point (cable 1)"),
    ("platform", "platform from the hook (cable 2)"),
    ("load", "load from the hook (cables 2 and 3)"),
)
_WRENCH = (("F_x", "N"), ("F_y", "N"), ("tau_z", "N.m"))
_COLOURS = ("C0", "C1", "C2", "C3", "C4", "C5", "C6", "C7")


@dataclass
class Panel:
    """One panel of plots.png: its lines on the run's time axis and what is marked on them."""

    title: str
    unit: str = ""
    lines: list[tuple[str, np.ndarray, dict[str, Any]]] = field(default_factory=list)
    #: (t0, t1) intervals to shade, their legend label
    shade: tuple[list[tuple[float, float]], str] | None = None
    #: horizontal lines: (value or a step series, label)
    hlines: list[tuple[np.ndarray | float, str]] = field(default_factory=list)
    band: tuple[float, float, float, str] | None = None  # (t from, low, high, label)
    ylim: tuple[float, float] | None = None
    #: the recorded signals it shows (which panels show the motors, the actuator)
    signals: list[str] = field(default_factory=list)


def _series(result: Any, name: str) -> np.ndarray | None:
    return np.asarray(result[name], dtype=float) if name in result else None


def body_offsets(q: np.ndarray, params: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
    """Horizontal offsets ``(n, 2)`` in metres (world x, y) of the hook from below the suspension
    point, of the platform from the hook and of the load from the hook, for joint angles ``q``
    ``(n, 7)``, by the model's kinematics (:meth:`fmus.plant.twin.PlantTwin.kinematics`) with the
    plant parameters ``params`` (FMU names, defaults for the rest).

    Examples
    --------
    >>> q = np.zeros((1, 7)); q[0, 0] = np.arcsin(0.1)        # cable 1 (0.75 m) 0.1 rad about x
    >>> {k: np.round(v[0], 6).tolist() for k, v in body_offsets(q).items()}
    {'hook': [-0.0, 0.075, 0.0], 'platform': [0.0, 0.075, 0.0], 'load': [0.0, 0.15, 0.0]}
    """
    from fmus.plant.twin import PlantParams, PlantTwin

    twin = PlantTwin(PlantParams.from_mapping(params))
    q = np.atleast_2d(np.asarray(q, dtype=float))
    zero = np.zeros(q.shape[1])
    out = {k: np.empty((q.shape[0], 3)) for k, _ in _BODIES}
    for i, row in enumerate(q):
        k = twin.kinematics(row, zero)
        hook = np.asarray(k["p_joint2"])
        out["hook"][i] = hook
        out["platform"][i] = np.asarray(k["p_platform"]) - hook
        out["load"][i] = np.asarray(k["p_load"]) - hook
    for v in out.values():
        v[:, 2] = 0.0  # the horizontal offset: the vertical part is the cable's length, not sway
    return out


def _plant_parameters(scenario: Mapping[str, Any]) -> dict[str, Any]:
    from fmus.plant.twin import PlantParams

    known = set(PlantParams.__dataclass_fields__)
    params = scenario.get("parameters") or {}
    return {k[6:]: v for k, v in params.items() if k.startswith("plant.") and k[6:].partition("[")[0] in known}


def _events(scenario: Mapping[str, Any]) -> list[tuple[float, str]]:
    """``(time, what)`` of every event and disturbance start of the scenario."""
    out = []
    for ev in scenario.get("events") or []:
        sets = ", ".join(f"{k} = {v}" for k, v in (ev.get("set") or {}).items())
        out.append((float(ev["at"]), sets))
    for d in scenario.get("disturbances") or []:
        start = float(d.get("start", 0.0))
        if start > 0.0:
            out.append((start, f"{d.get('kind', 'signal')} on {d.get('body') or d.get('port')} ({d['profile']})"))
    return sorted(out)


def _intervals(t: np.ndarray, flag: np.ndarray) -> list[tuple[float, float]]:
    """The time intervals where ``flag`` holds, each record covering up to the next one."""
    on = np.ravel(flag) > 0.5
    if not on.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    return [(float(t[a]), float(t[b - 1]) + dt) for a, b in zip(edges[::2], edges[1::2])]


def _motor_limit(scenario: Mapping[str, Any], t: np.ndarray) -> np.ndarray | float:
    """The motors' ``F_max`` over the run: the scenario's parameter (else the contract's default),
    changed by its events."""
    from fmus.actuator.contract import PLANAR6

    default = next(v.start for v in PLANAR6.variables if v.name == "F_max")
    f0 = float((scenario.get("parameters") or {}).get("actuator.F_max", default))
    changes = sorted(
        (float(ev["at"]), float(ev["set"]["actuator.F_max"]))
        for ev in scenario.get("events") or []
        if "actuator.F_max" in (ev.get("set") or {})
    )
    if not changes:
        return f0
    limit = np.full(t.shape, f0)
    for at, value in changes:
        limit[t >= at] = value
    return limit


@functools.cache
def _our_units() -> dict[str, dict[str, str]]:
    """``{FMU name: {port: unit}}`` of our FMUs (their contracts)."""
    from fmus.build import FMUS

    out: dict[str, dict[str, str]] = {}
    for spec in FMUS:
        contract = getattr(importlib.import_module(spec.contract_module), spec.contract_attr)
        units = {}
        for var in contract.variables:
            for i, name in enumerate(var.scalar_names()):
                if (u := var.element_unit(i)) is not None:
                    units[name] = u
        out[spec.name] = units
    return out


def _unit_of(scenario: Mapping[str, Any], signal: str) -> str | None:
    """The unit of ``block.port`` when the block is one of our FMUs (a default block or ``project:NAME``)."""
    block, _, port = signal.partition(".")
    fmu = {"plant": "plant", "actuator": "actuator_planar6", "estimator": "estimator"}.get(block)
    spec = ((scenario.get("system") or {}).get("blocks") or {}).get(block) or {}
    if isinstance(spec.get("fmu"), str):
        fmu = spec["fmu"][8:] if spec["fmu"].startswith("project:") else None
    units = _our_units().get(fmu or "", {})
    return units.get(port) or units.get(f"{port}[1]")


def _signal_panel(result: Any, scenario: Mapping[str, Any], title: str, signals: Sequence[str]) -> Panel:
    panel = Panel(title, signals=list(signals))
    missing, units = [], []
    for name in signals:
        s = _series(result, name)
        if s is None:
            missing.append(name)
            continue
        cols = s.reshape(s.shape[0], -1)
        units.append(_unit_of(scenario, name) if cols.shape[1] == 1 or "[" not in name else None)
        if cols.shape[1] == 1:
            panel.lines.append((name, cols[:, 0], {}))
        else:
            block = name.partition(".")[0]
            elems = [n for n in result.names if n.startswith(name + "[")]
            labels = elems if len(elems) == cols.shape[1] else [f"{name}[{i + 1}]" for i in range(cols.shape[1])]
            for j, label in enumerate(labels):
                u = _unit_of(scenario, label)
                units.append(u)
                panel.lines.append((label[len(block) + 1 :] if len(signals) == 1 else label, cols[:, j], {}))
    found = sorted({u for u in units if u})
    panel.unit = ", ".join(found)
    if missing:
        panel.title += f" (not recorded: {', '.join(missing)})"
    return panel


def _chosen_panels(result: Any, scenario: Mapping[str, Any], chosen: Any) -> list[Panel]:
    """The panels a scenario's ``plots:`` names: a list (one panel per block and port) or a mapping."""
    if isinstance(chosen, Mapping):
        return [_signal_panel(result, scenario, str(title), list(sigs)) for title, sigs in chosen.items()]
    groups: dict[str, list[str]] = {}
    for name in chosen:
        groups.setdefault(name.partition("[")[0], []).append(name)
    return [_signal_panel(result, scenario, title, sigs) for title, sigs in groups.items()]


def _own_panels(result: Any, scenario: Mapping[str, Any]) -> tuple[list[Panel], str]:
    """A system's own signals, one panel per block and port (constant ones left out), at most
    :data:`MAX_PANELS`; and what was left out, as text."""
    ports: dict[str, list[str]] = {}
    constant = []
    for name in result.names:
        x = np.asarray(result[name], dtype=float)
        if x.size and np.all(x == x[0]):
            constant.append(name)
            continue
        ports.setdefault(name.partition("[")[0], []).append(name)
    names = list(ports)
    panels = [_signal_panel(result, scenario, port, ports[port]) for port in names[:MAX_PANELS]]
    left = []
    if len(names) > MAX_PANELS:
        left.append(f"{len(names) - MAX_PANELS} more ports not shown ({', '.join(names[MAX_PANELS:])})")
    if constant:
        left.append(f"{len(constant)} constant signals left out")
    return panels, "; ".join(left)


def _sway_panels(result: Any, q: np.ndarray, scenario: Mapping[str, Any]) -> list[Panel]:
    from slungload.kpis import cable_angles_deg

    angles = cable_angles_deg(q)
    deg = Panel("sway: each cable's angle from the vertical", "deg")
    names = {
        "hook": "cable 1: hook",
        "platform": "cable 2: platform (rel. hook)",
        "load": "cable 3: load (rel. platform)",
    }
    for (key, label), c in zip(names.items(), _COLOURS):
        deg.lines.append((label, angles[key], {"color": c}))
    offsets = body_offsets(q, _plant_parameters(scenario))
    metres = Panel("sway: horizontal offsets, world x (solid) and y (dashed)", "m")
    for (key, label), c in zip(_BODIES, _COLOURS):
        metres.lines.append((label, offsets[key][:, 0], {"color": c}))
        metres.lines.append(("", offsets[key][:, 1], {"color": c, "ls": "--"}))
    return [deg, metres]


def _joint_panels(result: Any, q: np.ndarray, kpis: Mapping[str, Any], estimated: bool) -> list[Panel]:
    t = result.time
    q_hat = _series(result, "estimator.q_hat") if estimated else None
    times = kpis.get("response_time_s") or {}
    eqs = kpis.get("equilibrium_rad") or {}
    panels = []
    for title, idx in _JOINT_PANELS:
        cols = [i for i in idx if i < q.shape[1]]
        if not cols:
            continue
        panel = Panel(title + (" (dotted: the estimator's q_hat)" if q_hat is not None else ""), "rad")
        slowest: tuple[float, int] | None = None
        for i, c in zip(cols, _COLOURS):
            key = f"q{i + 1}"
            tr = times.get(key)
            said = f", 1 % by {tr:.3g} s" if tr is not None else (", not within 1 %" if key in times else "")
            panel.lines.append((JOINTS[i] + said, q[:, i], {"color": c}))
            if q_hat is not None:
                panel.lines.append(("", q_hat[:, i], {"color": c, "ls": ":"}))
            if tr is not None and (slowest is None or tr > slowest[0]):
                slowest = (float(tr), i)
        if slowest is not None and t.size:
            tr, i = slowest
            eq = float(eqs.get(f"q{i + 1}", 0.0))
            amp = float(np.max(np.abs(q[:, i] - eq)))
            panel.band = (tr, eq - 0.01 * amp, eq + 0.01 * amp, f"q{i + 1}'s 1 % band (response time {tr:.3g} s)")
        panels.append(panel)
    return panels


def _wrench_panel(result: Any, n_motor: int, f_max: float) -> Panel | None:
    t = result.time
    realized = _series(result, "actuator.u")
    commanded = [_series(result, f"controller.{n}") for n, _ in _WRENCH]
    if realized is None and all(c is None for c in commanded):
        return None
    panel = Panel(
        "wrench: commanded (solid) and realized by the motors (dashed)",
        "N (forces), N.m (tau_z)",
        signals=["actuator.u"],
    )
    lim = None
    if realized is not None and realized.size:
        lim = 1.25 * float(np.max(np.abs(realized))) or 1.0
    for j, ((name, unit), c) in enumerate(zip(_WRENCH, _COLOURS)):
        cmd = commanded[j]
        if cmd is not None:
            label = f"commanded {name}"
            peak_at = int(np.argmax(np.abs(cmd))) if cmd.size else 0
            if lim is not None and cmd.size and abs(cmd[peak_at]) > lim:
                label += f" (peaks {cmd[peak_at]:.4g} {unit} at {t[peak_at]:.3g} s: off the axis)"
            panel.lines.append((label, cmd, {"color": c}))
        if realized is not None:
            panel.lines.append((f"realized {name}", realized[:, j], {"color": c, "ls": "--"}))
    if lim is not None and any(
        c is not None and c.size and float(np.max(np.abs(c))) > lim for c in commanded
    ):  # the axis shows what the motors give; say why the command is beyond it
        panel.ylim = (-lim, lim)
        panel.title += f"; the axis spans what the {n_motor} x {f_max:.3g} N motors realized"
    return panel


def _motor_panel(result: Any, scenario: Mapping[str, Any], kpis: Mapping[str, Any]) -> tuple[Panel | None, float]:
    motors = _series(result, "actuator.F_motor")
    limit = _motor_limit(scenario, result.time)
    f_max = float(np.max(limit))
    if motors is None:
        return None, f_max
    panel = Panel("motor forces", "N", signals=["actuator.F_motor"])
    for i in range(motors.shape[1]):
        panel.lines.append((f"F{i + 1}", motors[:, i], {"color": _COLOURS[i % len(_COLOURS)]}))
    panel.hlines.append((limit, f"motor limit F_max {f_max:.3g} N"))
    return panel, f_max


def _saturation(result: Any, kpis: Mapping[str, Any]) -> tuple[list[tuple[float, float]], str] | None:
    flag = _series(result, "actuator.saturated")
    if flag is None:
        return None
    frac = kpis.get("saturated_fraction")
    share = f", {100 * frac:.2g} % of steps" if isinstance(frac, float) else ""
    return _intervals(result.time, flag), f"command not attainable (saturated records{share})"


def plot_run(
    result: Any,
    path: str | Path | BinaryIO,
    title: str = "",
    metadata: Mapping[str, str] | None = None,
    scenario: Mapping[str, Any] | None = None,
    kpis: Mapping[str, Any] | None = None,
) -> Path | BinaryIO | None:
    """Write the plots of ``result`` (a :class:`~cosim.master.Result`) to ``path`` (PNG; a path
    or a binary file), with ``metadata`` as PNG text chunks.

    ``scenario`` (the scenario's data) gives the events, the plant's and the actuator's
    parameters, the feedback and the ``plots:`` choice; ``kpis`` (the run's kpis.json) the
    response times, equilibria and the saturated share. The panels are described in the module
    docstring. Returns the path, or None when there is nothing to plot.

    Examples
    --------
    >>> from cosim.master import Result
    >>> import numpy as np, tempfile, os
    >>> r = Result(["osc.x"], np.linspace(0, 1, 11), np.linspace(0, 1, 11)[:, None])
    >>> plot_run(r, os.path.join(tempfile.mkdtemp(), "p.png")).suffix
    '.png'
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenario = scenario or {}
    if result.time.size == 0:
        return None
    panels, left = panels_of(result, scenario, kpis)
    if not panels:
        return None
    _draw(plt, panels, result.time, _events(scenario), title, left, path, metadata)
    return path if hasattr(path, "write") else Path(path)  # type: ignore[arg-type]


def panels_of(
    result: Any, scenario: Mapping[str, Any] | None = None, kpis: Mapping[str, Any] | None = None
) -> tuple[list[Panel], str]:
    """The panels :func:`plot_run` draws for ``result``, and what it left out (text, for the title).

    Each panel has a ``title``, a ``unit``, its ``lines`` ``(label, series, style)``, the
    ``signals`` it shows, and optionally ``hlines`` (the motor limit, the true L1), ``shade``
    (saturated intervals), ``band`` (a response-time band) and ``ylim``.

    Examples
    --------
    >>> from cosim.master import Result
    >>> r = Result(["osc.x", "osc.v"], np.linspace(0, 1, 11), np.c_[np.linspace(0, 1, 11), np.zeros(11)])
    >>> panels, left = panels_of(r)
    >>> [p.title for p in panels], left
    (['osc.x'], '1 constant signals left out')
    """
    scenario = scenario or {}
    kpis = kpis or {}
    t = result.time
    q = _series(result, "plant.q")
    plant = q is not None and q.ndim == 2 and q.shape[1] == len(JOINTS)
    chosen = scenario.get("plots")
    left = ""
    panels: list[Panel] = []
    if plant:
        assert q is not None
        panels += _sway_panels(result, q, scenario)
    if chosen:
        panels += _chosen_panels(result, scenario, chosen)
    elif plant:
        assert q is not None
        estimated = (scenario.get("system") or {}).get("feedback") == "estimator"
        panels += _joint_panels(result, q, kpis, estimated)
        if estimated and "estimator.L1_hat" in result:
            true_l1 = float(_plant_parameters(scenario).get("L1", _default_l1()))
            est = Panel("cable 1's length: the estimator's L1_hat and the plant's", "m")
            est.lines.append(("L1_hat (estimate)", _series(result, "estimator.L1_hat"), {"color": "C0"}))  # type: ignore[arg-type]
            est.hlines.append((true_l1, f"L1 (truth) {true_l1:.3g} m"))
            panels.append(est)
        motor, f_max = _motor_panel(result, scenario, kpis)
        n_motor = _series(result, "actuator.F_motor")
        wrench = _wrench_panel(result, n_motor.shape[1] if n_motor is not None else 0, f_max)
        panels += [p for p in (wrench, motor) if p is not None]
    else:
        panels, left = _own_panels(result, scenario)
    sat = _saturation(result, kpis) if plant else None
    for p in panels:
        if sat is not None and sat[0] and any(n.startswith("actuator.") for n in p.signals):
            p.shade = sat
        if any(n.partition("[")[0] == "actuator.F_motor" for n in p.signals) and not p.hlines:
            limit = _motor_limit(scenario, t)
            p.hlines.append((limit, f"motor limit F_max {float(np.max(limit)):.3g} N"))
    return panels, left


def _default_l1() -> float:
    from fmus.plant.contract import PARAMETER_DEFAULTS

    return float(PARAMETER_DEFAULTS["L1"])


def _draw(plt, panels, t, events, title, left, path, metadata) -> None:
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 1.9 * len(panels) + 0.6), sharex=True, squeeze=False)
    for k, (ax, p) in enumerate(zip(axes[:, 0], panels)):
        for label, series, style in p.lines:
            ax.plot(t, np.ravel(series), lw=1.0, label=label or None, **style)
        for value, label in p.hlines:
            y = np.broadcast_to(np.asarray(value, dtype=float), t.shape)
            ax.plot(t, y, color="k", lw=1.0, ls="-.", label=label)
        if p.shade is not None:
            for i, (a, b) in enumerate(p.shade[0]):  # an edge line too: a record's span may be under a pixel
                ax.axvspan(a, b, color="C3", alpha=0.2, lw=1.2, ec="C3", label=p.shade[1] if i == 0 else None)
        if p.band is not None:
            t0, lo, hi, label = p.band
            ax.fill_between([t0, float(t[-1])], lo, hi, color="0.5", alpha=0.35, lw=0, label=label)
            ax.axvline(t0, color="0.4", lw=0.8, ls=":")
        for at, what in events:
            ax.axvline(at, color="C3", lw=1.0, ls="--")
            if k == 0:
                ax.annotate(
                    f"event {at:g} s: {what}",
                    (at, 1.0),
                    xycoords=("data", "axes fraction"),
                    xytext=(3, -3),
                    textcoords="offset points",
                    va="top",
                    fontsize=7,
                    color="C3",
                )
        if p.ylim is not None:
            ax.set_ylim(*p.ylim)
        ax.set_ylabel(p.unit)
        ax.set_title(p.title, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6.5, ncol=3 if len(p.lines) > 4 else 1, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    heading = title + (f"\n{left}" if left else "")
    if heading:
        fig.suptitle(heading, fontsize=10)
    fig.tight_layout()
    out = path if hasattr(path, "write") else Path(path)
    fig.savefig(out, dpi=80, format="png", metadata=dict(metadata or {}))
    plt.close(fig)
