"""The built-in default system: our FMUs (built on demand) wired by the names of the FMU contract.

This is the one module of :mod:`cosim` that knows the project's signal names; everything else
treats every FMU as a block with ports.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import errors
from .blocks import Block, FunctionBlock
from .registry import register_controller
from .system import System, resolve_ports

__all__ = [
    "DEFAULT_STEPS",
    "DEFAULT_FMUS",
    "DISTURBANCE_PORTS",
    "WRENCH",
    "project_fmu",
    "default_block_names",
    "wire_default",
    "register_builtin_controllers",
    "register_builtin_kpis",
    "plant_kpis",
    "PLANT_CONTRACT",
    "observer_blocks",
]

#: Communication step of each of our FMUs in the default system (seconds).
DEFAULT_STEPS = {"plant": 1e-3, "actuator": 1e-3, "estimator": 1e-3}
#: Which of our FMUs each default block is (a scenario swaps a block's FMU to change it,
#: e.g. ``actuator`` to the omnidirectional ``actuator_omni8``).
DEFAULT_FMUS = {"plant": "plant", "actuator": "actuator_planar6", "estimator": "estimator"}
#: ``disturbances[].body`` aliases (``on`` would read as a YAML 1.1 boolean).
DISTURBANCE_PORTS = {"platform": "plant.F_wind_platform", "load": "plant.F_wind_load"}
#: The wrench a controller commands, in the platform body frame.
WRENCH = ("F_x", "F_y", "tau_z")
_MEASUREMENTS = ("v_platform_body", "euler_platform", "imu_load_acc", "imu_load_gyro")
_FEEDBACK = {"true_state": {"q": "plant.q", "qd": "plant.qd"},
             "estimator": {"q": "estimator.q_hat", "qd": "estimator.qd_hat"}}


def project_fmu(name: str, build_dir: Path | None = None) -> Path:
    """Path of our FMU ``name``, built first when missing or stale (as ``slungload build`` does).

    ``name`` is one of our FMUs (``plant``, ``actuator_planar6``...), the FMI 2.0 build, or with
    ``@fmi3`` (``plant@fmi3``) its FMI 3.0 build (``@fmi2`` names the default explicitly).

    Raises
    ------
    FmuError
        The project has no FMU of that name or version, or the build failed (with the
        compiler's log).
    """
    try:
        from fmus import build
    except ImportError as exc:
        raise errors.FmuError(f"cannot build our FMU '{name}': the fmus package is missing ({exc})") from exc
    base, at, version = name.partition("@")
    specs = {s.name: s for s in build.FMUS}
    if base not in specs:
        raise errors.FmuError(f"the project has no FMU '{base}' (it has: {', '.join(specs)})")
    versions = {f"fmi{v}": v for v in build.FMI_VERSIONS}
    if at and version not in versions:
        raise errors.FmuError(f"'{name}': after '@' one of {', '.join(versions)} expected, not '{version}'")
    try:
        return Path(build.build_fmu(specs[base], build_dir, fmi=versions[version] if at else 2))
    except build.BuildError as exc:
        raise errors.FmuError(f"building our FMU '{name}' failed:\n{exc}") from exc


def default_block_names() -> list[str]:
    """Which of our FMUs (plant, actuator, estimator) this checkout can build."""
    try:
        from fmus import build
    except ImportError:
        return []
    have = {s.name for s in build.FMUS}
    return [n for n in DEFAULT_STEPS if DEFAULT_FMUS[n] in have]


def _has(system: System, ref: str, kind: str) -> list[str] | None:
    block, _, port = ref.partition(".")
    b = system.blocks.get(block)
    if b is None:
        return None
    return resolve_ports(b.outputs if kind == "out" else b.inputs, port)


def _link(system: System, src: str, dst: str) -> None:
    s, d = _has(system, src, "out"), _has(system, dst, "in")
    if s is not None and d is not None and len(s) == len(d):
        system.connect(src, dst)


def wire_default(system: System, feedback: str = "true_state") -> None:
    """Connect plant, actuator, estimator and controller by the names of the contract.

    Only connections whose two ends exist are made, so any subset of the default blocks works.
    The controller's ``q``/``qd`` come from the plant (``true_state``) or the estimator; its other
    inputs come from a same-named output of the plant, actuator or estimator.
    """
    if feedback not in _FEEDBACK:
        raise errors.ScenarioError(f"feedback must be one of {', '.join(_FEEDBACK)}, got '{feedback}'")
    has_act = "actuator" in system.blocks
    for i, w in enumerate(WRENCH, start=1):
        if has_act:
            _link(system, f"controller.{w}", f"actuator.u_cmd[{i}]")
            _link(system, f"actuator.u[{i}]", f"plant.{w}")
            _link(system, f"actuator.u[{i}]", f"estimator.{w}")
        else:
            _link(system, f"controller.{w}", f"plant.{w}")
            _link(system, f"controller.{w}", f"estimator.{w}")
    for m in _MEASUREMENTS:
        _link(system, f"plant.{m}", f"estimator.{m}")
    ctrl = system.blocks.get("controller")
    if ctrl is None:
        return
    fb = _FEEDBACK[feedback]
    if feedback == "estimator" and "estimator" not in system.blocks:
        raise errors.ScenarioError("feedback 'estimator' needs an estimator block, and the system has none")
    for base, src in fb.items():
        _link(system, src, f"controller.{base}")
    bases = sorted({p.partition("[")[0] for p in ctrl.inputs} - set(fb))
    for base in bases:
        for producer in ("plant", "actuator", "estimator"):
            if _has(system, f"{producer}.{base}", "out") is not None:
                _link(system, f"{producer}.{base}", f"controller.{base}")
                break


def observer_blocks(system: System) -> list[str]:
    """Our default blocks that only watch the run: the estimator when nothing reads its outputs
    (``feedback: true_state``). A failure of theirs is recorded and the run goes on without them."""
    drivers = {w.src_block for w in system.wires()}
    return [n for n in ("estimator",) if n in system.blocks and n not in drivers]


def _zero_controller(name: str, step: float, gains: Mapping[str, Any], nominal: Mapping[str, Any]) -> Block:
    """No control: the wrench is zero (the uncontrolled swing)."""
    if gains:
        raise ValueError(f"controller 'none' takes no gains, got {sorted(gains)}")
    return FunctionBlock(name, step, {}, {w: 1 for w in WRENCH}, lambda t, u: {})


def register_builtin_controllers() -> None:
    """Register the controllers cosim ships itself (``none``); control laws live in ``controllers``."""
    register_controller("none", _zero_controller)


#: The outputs by which a system is recognized as holding our plant (its contract, README).
PLANT_CONTRACT = ("plant.q", 7)


def plant_kpis(result: Any) -> dict[str, Any] | None:
    """KPIs of the slung-load system, or ``None`` when the system lacks our plant's ``q[1..7]``.

    Every joint's error is taken about the run's own equilibrium ``q_i,eq``
    (:func:`cosim.kpi.equilibrium`: from the last three extrema, or the final value), so a
    non-zero reference (Fig 7) or a wind (Figs 9, 11) is no special case.

    - ``equilibrium_rad.qi``: that ``q_i,eq``.
    - ``response_time_s.qi``: earliest time after which ``|q_i - q_i,eq|`` stays within 1 % of its
      largest value over the run; ``null`` when not settled by the end.
    - ``peak_rad.qi``: the paper's "absolute maximum overshoot during the transient": the largest
      ``|q_i - q_i,eq|`` after it first changes sign (the largest when it starts at zero).
    - ``max_abs_rad.qi``: the largest ``|q_i|`` over the run, initial value included.
    - ``stability``: ``stable``, ``marginal``, ``unstable`` or ``undecided``, the worst over the
      joints of :func:`cosim.kpi.envelope_rate` (the fitted exponential rate of the error's
      envelope over the second half of the run); ``undecided`` when the run did not complete.
      ``stability_fit`` holds each joint's fit (``joints``) and the rate of the slowest mode:
      ``rate_1_s``, ``stderr_1_s`` of the ``joint`` that measures it best among those of that
      class told by their rate (basis ``fit`` or ``rate near zero``), measured to 10 % and agreeing
      within three standard errors with the largest rate (else the one with the smallest
      ``stderr_1_s``); ``null`` when no joint's rate told the class.
    - ``stable``: ``true`` when ``stability`` is ``stable``, ``false`` when ``unstable``, ``null``
      when it cannot be told (``marginal``, ``undecided``).
    - ``energy_metric``: final ``actuator.E_metric``; ``max_motor_force_N``: peak
      ``|actuator.F_motor|``; ``saturated_fraction``: share of records with ``actuator.saturated``
      set. ``null`` when the system has no actuator.
    """
    import numpy as np

    from .kpi import (
        envelope_rate,
        equilibrium,
        overshoot,
        peak_abs,
        response_time,
        worst_class,
    )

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


def register_builtin_kpis() -> None:
    """Register :func:`plant_kpis` as the KPI set ``slungload``."""
    from .kpi import register_kpis

    register_kpis("slungload", plant_kpis)
