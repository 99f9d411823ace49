"""SSP systems run: what :func:`cosim.ssp.read.load_ssp` read, mapped onto blocks, connections and a master."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.fmi.block import FmuBlock
from cosim.fmi.file import inspect_fmu
from cosim.master import DEFAULT_STEP
from cosim.ssp.read import (
    KIND_CAUSALITY,
    TYPES,
    SspSystem,
    Unit,
    component_interface,
    fmu_units,
    load_ssp,
    unit_conversion,
)
from cosim.system import System

__all__ = ["build_system", "assemble_ssp", "is_system_file"]


def _var_unit(v: Any) -> str | None:
    unit = getattr(v, "unit", None)
    if unit is None and getattr(v, "declaredType", None) is not None:
        unit = getattr(v.declaredType, "unit", None)
    return unit


def _hold(values: dict[str, float]) -> Callable[[float, Mapping[str, Any]], Mapping[str, Any]]:
    """A :class:`FunctionBlock` function whose outputs are ``values`` whatever its inputs."""
    return lambda t, u: values


def build_system(ssp: SspSystem, step: float) -> tuple[System, list[str]]:
    """The blocks and connections of ``ssp``, and notes on what was mapped how.

    Parameters
    ----------
    ssp : SspSystem
        From :func:`cosim.ssp.read.load_ssp`.
    step : float
        Communication step (s) of the components without an OSP ``StepSizeHint``.

    Each component becomes an :class:`~cosim.fmi.block.FmuBlock` of the same name (step: its OSP
    ``StepSizeHint``, else ``step``), its bound parameters set before initialization (converted
    to the FMU's unit when the value names another), each component-to-component connection a
    connection of the system. A connection between connectors of different units, or with a
    ``LinearTransformation``, or both (the unit conversion first, as SSP 1.0 orders them),
    becomes a ``scale``/``offset`` mapping of the end connector's input (ours = scale * vendor +
    offset). A value bound to an unconnected input is held on it by a source block
    ``ssp_start_<component>`` (as libcosim applies such a binding). Connections to or from the
    system's own connectors leave those component inputs undriven (they hold their start values)
    and are listed in the notes.

    Raises
    ------
    ScenarioError
        Every mismatch between the SSD and its FMUs (unknown variables, kinds against
        causalities, types, units), listed at once.
    """
    problems: list[str] = []
    notes: list[str] = []
    infos = {}
    for name, comp in ssp.components.items():
        try:
            infos[name] = inspect_fmu(comp.fmu)
        except errors.CosimError as exc:
            problems.append(f"{ssp.where(comp.line)}: component '{name}': {exc}")
    units_of_fmu = {n: fmu_units(i.description) for n, i in infos.items()}

    def unit_def(comp: str, unit: str, here: str) -> Unit | None:
        u = ssp.units.get(unit) or units_of_fmu.get(comp, {}).get(unit)
        if u is None:
            problems.append(
                f"{here}: unit '{unit}' is not defined (neither in the SSD's or SSV's <ssc:Units> "
                f"nor in the FMU's UnitDefinitions)"
            )
        return u

    def conversion(comp_a: str, unit_a: str, comp_b: str, unit_b: str, here: str) -> tuple[float, float] | None:
        """``(scale, offset)`` from ``unit_a`` of ``comp_a`` to ``unit_b`` of ``comp_b``; None (problem noted)."""
        a, b = unit_def(comp_a, unit_a, here), unit_def(comp_b, unit_b, here)
        if a is None or b is None:
            return None
        try:
            return unit_conversion(a, b)
        except errors.ScenarioError as exc:
            problems.append(f"{here}: {exc.message}")
            return None

    unit_of: dict[tuple[str, str], str | None] = {}
    for name, comp in ssp.components.items():
        info = infos.get(name)
        if info is None:
            continue
        variables = info.variables
        for con in comp.connectors.values():
            here = f"{ssp.where(con.line)}: component '{name}' connector '{con.name}'"
            v = variables.get(con.name)
            if v is None:
                problems.append(f"{here}: the FMU {comp.fmu.name} has no variable '{con.name}'")
                continue
            want = KIND_CAUSALITY.get(con.kind)
            if want is not None and v.causality != want:
                problems.append(f"{here}: kind '{con.kind}' but the FMU's variable has causality '{v.causality}'")
            if con.type is not None and v.type not in TYPES[con.type]:
                problems.append(f"{here}: type {con.type} but the FMU's variable is {v.type}")
            fu = _var_unit(v)
            if con.unit is not None and fu is not None and con.unit != fu:
                problems.append(
                    f"{here}: unit '{con.unit}' but the FMU declares '{fu}' for it "
                    "(a conversion between a connector and its own FMU is not supported)"
                )
            unit_of[(name, con.name)] = con.unit or fu

    mappings: dict[str, dict[str, dict[str, Any]]] = {n: {} for n in ssp.components}
    links: list[tuple[str, str]] = []
    for c in ssp.connections:
        here = f"{ssp.where(c.line)}: connection {c}"
        if c.start_element is None or c.end_element is None:
            if c.end_element is not None:
                notes.append(
                    f"{c}: the system input '{c.start_connector}' is not driven here; "
                    f"'{c.end_element}.{c.end_connector}' holds its start value"
                )
            else:
                notes.append(f"{c}: a system output (the value is in the log as the component's port)")
            continue
        if c.start_element not in infos or c.end_element not in infos:
            continue
        su, du = unit_of.get((c.start_element, c.start_connector)), unit_of.get((c.end_element, c.end_connector))
        scale, offset = 1.0, 0.0
        if su and du and su != du and not c.suppress_unit_conversion:
            so = conversion(c.start_element, su, c.end_element, du, here)
            if so is None:
                continue
            scale, offset = so
            lt = ""
            if c.factor is not None:
                # SSP 1.0: the unit conversion first, then the transformation on the converted value,
                # end = factor * convert(start) + offset; with start = scale * convert(start) + offset_u
                # (our mapping), start = (scale / factor) * end + (offset_u - scale * offset / factor)
                lt_offset = c.offset or 0.0
                scale, offset = scale / c.factor, offset - scale * lt_offset / c.factor
                lt = f", then LinearTransformation factor {c.factor!r}, offset {lt_offset!r}"
            notes.append(
                f"{c}: converted from '{su}' to '{du}'{lt} (ours = {scale!r} * vendor + {offset!r} at the input)"
            )
        elif c.factor is not None:
            # end = factor * start + offset, so start = end / factor - offset / factor
            scale, offset = 1.0 / c.factor, -(c.offset or 0.0) / c.factor
            notes.append(f"{c}: LinearTransformation factor {c.factor!r}, offset {c.offset!r}")
        # an identity map too when the SSP suppresses a conversion between different units: an
        # explicit mapping keeps the master's own unit conversion (cosim.fmi.units) off that input
        suppressed = bool(c.suppress_unit_conversion and su and du and su != du)
        if (scale, offset) != (1.0, 0.0) or suppressed:
            if c.end_connector in mappings[c.end_element]:
                problems.append(f"{here}: input '{c.end_element}.{c.end_connector}' is converted twice")
            mappings[c.end_element][c.end_connector] = {"variable": c.end_connector, "scale": scale, "offset": offset}
        links.append((f"{c.start_element}.{c.start_connector}", f"{c.end_element}.{c.end_connector}"))

    params: dict[str, dict[str, float]] = {}
    held: dict[str, dict[str, float]] = {}  # bound start values of inputs, held by a source block
    driven = {dst for _, dst in links}
    for name, comp in ssp.components.items():
        info = infos.get(name)
        if info is None:
            continue
        out: dict[str, float] = {}
        for pname, (value, unit, here) in comp.parameters.items():
            v = info.variables.get(pname)
            if v is None:
                problems.append(f"{here}: component '{name}': the FMU {comp.fmu.name} has no variable '{pname}'")
                continue
            if v.causality not in ("parameter", "input"):
                problems.append(
                    f"{here}: component '{name}': '{pname}' has causality '{v.causality}', "
                    "expected a parameter (or an input's start value)"
                )
                continue
            x = float(value)
            fu = _var_unit(v)
            if unit is not None and unit != fu:
                if fu is None:
                    problems.append(f"{here}: given in '{unit}' but the FMU declares no unit for '{pname}'")
                    continue
                so = conversion(name, fu, name, unit, here)
                if so is None:
                    continue
                x = so[0] * x + so[1]
                notes.append(f"{name}.{pname}: {value!r} {unit} = {x!r} {fu}")
            if not math.isfinite(x):
                problems.append(f"{here}: value {x!r} is not finite")
                continue
            if v.causality == "input":
                if f"{name}.{pname}" in driven:
                    notes.append(f"{name}.{pname}: the bound start value {x!r} is overridden by its connection")
                else:
                    held.setdefault(name, {})[pname] = x
                continue
            out[pname] = x
        params[name] = out

    if problems:
        raise errors.ScenarioError(f"{ssp.ssd}: the system does not fit its FMUs", problems)
    system = System()
    for name, comp in ssp.components.items():
        try:
            system.add(
                FmuBlock(
                    name,
                    comp.fmu,
                    comp.step or step,
                    mapping=mappings[name] or None,
                    parameters=params[name],
                    interface=component_interface(comp),  # the SSD's implementation= (None: the FMU's choice)
                )
            )
        except errors.CosimError as exc:
            problems.append(f"{ssp.where(comp.line)}: component '{name}': {exc.message}")
            problems.extend(f"{ssp.where(comp.line)}: component '{name}': {p}" for p in exc.problems)
    for src, dst in links:
        system.connect(src, dst)
    for name, values in held.items():
        src = f"ssp_start_{name}"
        ports = {f"v{i}": 1 for i in range(1, len(values) + 1)}
        consts = {f"v{i}": x for i, x in enumerate(values.values(), start=1)}
        system.add(FunctionBlock(src, step, {}, ports, _hold(consts)))
        for i, pname in enumerate(values, start=1):
            system.connect(f"{src}.v{i}", f"{name}.{pname}")
        notes.append(f"{name}: inputs {', '.join(values)} hold their bound values (block '{src}')")
    if problems:
        raise errors.ScenarioError(f"{ssp.ssd}: the system cannot be set up", problems)
    return system, notes


def is_system_file(path: str | Path) -> bool:
    """Whether ``path`` is a system file that :func:`assemble_ssp` reads: an ``.ssp``, an ``.ssd`` or an
    OSP system structure (:func:`cosim.ssp.osp.is_osp_file`)."""
    from cosim.ssp.osp import is_osp_file

    return Path(path).suffix.lower() in (".ssp", ".ssd") or is_osp_file(path)


def assemble_ssp(
    path: str | Path, step: float | None = None, duration: float | None = None, log_rate: float = 100.0
) -> Any:
    """A ready :class:`~cosim.scenario.assemble.Assembly` for the system of an ``.ssp``, an ``.ssd`` or an
    ``OspSystemStructure.xml`` (:mod:`cosim.ssp.osp`).

    Parameters
    ----------
    path : str or Path
        The SSP system.
    step, duration : float, optional
        Base step and length of the run (s), overriding the file's.
    log_rate : float
        Recording rate (Hz).

    The base step is ``step``, else the OSP ``FixedStepAlgorithm``'s ``baseStepSize``, else 1 ms;
    the run lasts ``duration``, else ``stopTime - startTime`` of the ``DefaultExperiment``.

    Raises
    ------
    ScenarioError
        The file cannot be read or mapped (see :func:`load_ssp`, :func:`build_system`), or it
        gives no duration and none was passed.
    """
    from cosim.master import Master
    from cosim.observe.bonds import attach_bonds, plan_bonds
    from cosim.scenario.assemble import Assembly
    from cosim.scenario.load import Scenario
    from cosim.ssp.osp import OspSystem, is_osp_file, load_osp

    ssp = load_osp(path) if is_osp_file(path) else load_ssp(path)
    h = float(step if step is not None else (ssp.base_step or DEFAULT_STEP))
    if duration is None:
        if ssp.stop_time is None:
            raise errors.ScenarioError(
                f"{ssp.ssd}: no DefaultExperiment stopTime; give the duration "
                "(slungload run FILE.ssp --duration SECONDS)"
            )
        duration = ssp.stop_time - ssp.start_time
    n_steps = round(duration / h)
    if n_steps <= 0 or abs(n_steps * h - duration) > 1e-9 * max(duration, h):
        raise errors.ScenarioError(f"{ssp.ssd}: duration {duration!r} s is not a positive multiple of the step {h!r} s")
    system, notes = build_system(ssp, h)
    notes = ssp.notes + notes
    data = {
        "name": ssp.name or Path(path).stem,
        "description": f"SSP system '{ssp.name}' from {path}",
        "simulation": {"duration": duration, "step": h, "t0": ssp.start_time},
        "logging": {"rate": log_rate},
    }
    sc = Scenario(data, Path(path))
    try:
        master = Master(system, h, t0=ssp.start_time, log_every=max(1, round(1.0 / (log_rate * h))))
    except errors.CosimError as exc:
        raise errors.ScenarioError(f"{ssp.ssd}: {exc.message}", exc.problems) from exc
    if isinstance(ssp, OspSystem) and ssp.bonds:  # power ports joined by group, or powerBond pairs
        bonds, bad = plan_bonds(master, ssp.bonds, lambda *keys: f"{ssp.ssd}: bond {keys[0]}")
        if bad:
            raise errors.ScenarioError(f"{ssp.ssd}: the power bonds cannot be measured", bad)
        attach_bonds(master, bonds)
        notes.append(f"power bonds measured (kpis.json bonds): {', '.join(b.name for b in bonds)}")
    return Assembly(sc, system, master, n_steps, h, notes=notes, keep=ssp)
