"""From a validated scenario to a ready master: blocks, swaps, parameters, wiring, sources, events."""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from cosim import errors, plugins
from cosim.blocks import Block, FunctionBlock, parse_port_ref
from cosim.coupling import coupling_options
from cosim.fmi import ports, units
from cosim.fmi.block import FmuBlock
from cosim.fmi.file import PortMap, Requirement, inspect_fmu, parse_mapping
from cosim.master import Event, Master
from cosim.observe.bonds import BOND_KPIS, attach_bonds, bonds_of, plan_bonds
from cosim.scenario.load import Scenario
from cosim.scenario.registry import is_code_reference, make_controller
from cosim.scenario.signals import make_block
from cosim.system import System, resolve_ports

__all__ = ["Assembly", "assemble", "profile_function", "resolve_fmu_path", "missing_requirements", "MAX_RECORD_BYTES"]

#: Largest in-memory record of a run (records x signals x 8 bytes); a longer run lowers logging.rate.
MAX_RECORD_BYTES = 1 << 30
_INTEGER_TYPES = {"Integer", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64", "Enumeration"}


@dataclass
class Assembly:
    """A scenario turned into a master, with what the run needs besides."""

    scenario: Scenario
    system: System
    master: Master
    n_steps: int
    step: float
    #: How the system was mapped (an SSP import's unit conversions, undriven system inputs).
    notes: list[str] = field(default_factory=list)
    #: What the system's files depend on while it runs (an SSP's extracted folder).
    keep: Any = None


def profile_function(
    profile: str, value: np.ndarray, start: float, duration: float | None
) -> Callable[[float], np.ndarray]:
    """A disturbance profile as a function of time.

    ``constant``: ``value`` from ``t = 0``; ``step``: 0 before ``start``, ``value`` from it on;
    ``ramp``: 0 before ``start``, rising linearly to ``value`` over ``duration``, then held.

    Examples
    --------
    >>> f = profile_function("ramp", np.array([5.0]), 5.0, 2.5)
    >>> [float(f(t)[0]) for t in (0.0, 5.0, 6.25, 7.5, 9.0)]
    [0.0, 0.0, 2.5, 5.0, 5.0]
    """
    zero = np.zeros_like(value)
    if profile == "constant":
        return lambda t: value
    if profile == "step":
        return lambda t: value if t >= start else zero
    if profile == "ramp":
        d = float(duration or 0.0)
        if d <= 0.0:
            return lambda t: value if t >= start else zero
        return lambda t: value * min(max((t - start) / d, 0.0), 1.0)
    raise errors.ScenarioError(f"unknown profile '{profile}'")


def _vector(v: Any) -> np.ndarray:
    return np.atleast_1d(np.asarray(v, dtype=float))


def _expand_values(block: Block | None, port: str, value: Any, names: list[str]) -> dict[str, float] | str:
    """``{scalar name: value}`` for a (possibly whole-array) parameter; a message when it fails."""
    vals = _vector(value)
    scalars = resolve_ports(names, port)
    if scalars is None:
        return f"no such parameter '{port}'"
    if vals.size != len(scalars):
        return f"'{port}' has {len(scalars)} elements, got {vals.size} values"
    return dict(zip(scalars, map(float, vals)))


def assemble(
    scenario: Scenario, build_dir: Path | None = None, allow_code: bool = False, notes: list[str] | None = None
) -> Assembly:
    """Build the system and master of ``scenario``; every problem found is listed at once.

    ``allow_code`` lets ``controller.name: module:factory`` import that module. With ``notes``
    (validation), such a controller is left out and a note says so, instead of a problem.

    Raises
    ------
    ScenarioError
        Missing files, unknown blocks, ports, parameters or controllers, bad FMUs, bad wiring.
    """
    sc = scenario
    defaults = plugins.default_system()
    problems: list[str] = []
    missing = missing_requirements(sc.data.get("requires", []))
    if missing:
        raise errors.ScenarioError(
            f"{sc.where('requires')}: scenario '{sc.name}' needs packages that are not installed: "
            f"{', '.join(missing)} (pip install {' '.join(missing)}"
            + "".join(f", or the extra that has them all: pip install '{x}'" for x in extras_providing(missing)[:1])
            + ")"
        )
    sim = sc.data["simulation"]
    h = float(sim.get("step", 1e-3))
    t0 = float(sim.get("t0", 0.0))
    duration = float(sim["duration"])
    sys_cfg = sc.data.get("system", {}) or {}
    remove = set(sys_cfg.get("remove", []))
    custom = sys_cfg.get("blocks", {}) or {}

    # parameters, grouped per block (initial_state goes where the default system says: INITIAL_STATE)
    params: dict[str, dict[str, Any]] = {}
    for ref, value in (sc.data.get("parameters") or {}).items():
        b, p = parse_port_ref(ref)
        params.setdefault(b, {})[p] = (value, ("parameters", ref))
    for key, value in (sc.data.get("initial_state") or {}).items():
        if key not in defaults.INITIAL_STATE:
            problems.append(
                f"{sc.where('initial_state', key)}: the default system takes no 'initial_state.{key}' "
                f"(it takes: {', '.join(defaults.INITIAL_STATE) or 'nothing'})"
            )
            continue
        b, p = parse_port_ref(defaults.INITIAL_STATE[key])
        params.setdefault(b, {})[p] = (value, ("initial_state", key))

    system = System()
    defaults_present: dict[str, FmuBlock] = {}
    #: each default block's parameter problems, reported where the parameters of blocks are
    default_problems: dict[str, list[str]] = {}
    for name in defaults.default_block_names():
        if name in remove:
            continue
        own = params.get(name, {}) if name not in custom else {}  # a swapped block takes its own
        try:
            path = defaults.project_fmu(defaults.DEFAULT_FMUS[name], build_dir)
            values, problems_of = _default_parameters(sc, name, path, own)
            block = FmuBlock(name, path, defaults.DEFAULT_STEPS[name], parameters=values)
        except errors.CosimError as exc:
            problems.append(f"{sc.where('system')}: default block '{name}': {exc}")
            continue
        default_problems[name] = problems_of(block)
        defaults_present[name] = block
        system.add(block)
    known = set(defaults.default_block_names())
    for name in remove:
        if name not in known and name not in custom:
            problems.append(f"{sc.where('system', 'remove')}: no default block '{name}' to remove")

    ctrl_cfg = sc.data.get("controller")
    if ctrl_cfg is not None and notes is not None and not allow_code and is_code_reference(ctrl_cfg["name"]):
        notes.append(
            f"{sc.where('controller', 'name')}: controller '{ctrl_cfg['name']}' is code to import: "
            "not imported, not checked (validate never imports code; run needs --allow-code)"
        )
        ctrl_cfg = None
    if ctrl_cfg is not None:
        try:
            system.add(
                make_controller(
                    ctrl_cfg["name"],
                    float(ctrl_cfg.get("step", h)),
                    ctrl_cfg.get("gains"),
                    ctrl_cfg.get("nominal"),
                    allow_code=allow_code,
                )
            )
        except errors.CosimError as exc:
            problems.append(f"{sc.where('controller', 'name')}: {exc}")

    # provisional wiring of the default blocks tells which ports a swapped FMU must offer
    try:
        defaults.wire_default(system, sys_cfg.get("feedback", "true_state"))
    except errors.CosimError as exc:
        problems.append(f"{sc.where('system', 'feedback')}: {exc}")
    try:
        used = system.wires()
    except errors.ConnectionError as exc:
        used = []
        problems.extend(f"{sc.where('system')}: {p}" for p in exc.problems)

    for name, cfg in custom.items():
        if "python" in cfg:
            try:
                pblock = make_block(cfg["python"], name, float(cfg.get("step", h)), cfg.get("options"))
            except errors.CosimError as exc:
                problems.append(f"{sc.where('system', 'blocks', name, 'python')}: {exc}")
                continue
            (system.replace if name in system.blocks else system.add)(pblock)
            continue
        try:
            fmu = resolve_fmu_path(cfg["fmu"], sc.folder, build_dir)
        except errors.CosimError as exc:
            problems.append(f"{sc.where('system', 'blocks', name, 'fmu')}: {exc}")
            continue
        reqs: dict[str, Requirement] = {}
        for w in used:
            if w.src_block == name:
                reqs[w.src_port] = Requirement("output")
            if w.dst_block == name:
                reqs[w.dst_port] = Requirement("input")
        block_params, bad = _block_parameters(sc, name, cfg, params.pop(name, {}), fmu)
        problems.extend(bad)
        step = float(cfg.get("step", defaults.DEFAULT_STEPS.get(name, h)))
        try:
            mapping = _unit_mapping(name, fmu, cfg.get("mapping"), system.blocks.get(name))
        except errors.CosimError as exc:
            where = sc.where("system", "blocks", name, "mapping" if cfg.get("mapping") else "fmu")
            problems.extend(f"{where}: {p}" for p in (exc.problems or [exc.message]))
            continue
        try:
            block = FmuBlock(
                name,
                fmu,
                step,
                mapping=mapping,
                parameters=block_params,
                requirements=reqs,
                feedthrough=cfg.get("feedthrough"),
                allow_execution_tool=bool(cfg.get("allow_execution_tool", False)),
                interface=cfg.get("interface"),
                solver=cfg.get("solver"),
            )
        except errors.CosimError as exc:
            where = sc.where("system", "blocks", name, "fmu")
            problems.append(f"{where}: {exc.message}")
            problems.extend(f"{where}: {p}" for p in exc.problems)
            continue
        problems.extend(
            f"{sc.where('system', 'blocks', name, 'parameters')}: block '{name}': {m}"
            for m in _type_problems(block, block_params)
        )
        if name in system.blocks:
            system.replace(block)
        else:
            system.add(block)

    # parameters of the default blocks (set when each was built): their problems, or the blocks
    # that take no parameters
    for name, pset in params.items():
        old = defaults_present.get(name)
        if old is None or system.blocks.get(name) is not old:
            kind = (
                "not an FMU block (controller settings go under controller.gains)"
                if name in system.blocks
                else "no such block"
            )
            for _, where in pset.values():
                problems.append(f"{sc.where(*where)}: block '{name}': {kind}")
            continue
        problems.extend(default_problems[name])

    _apply_seed(sc, system)
    for c in sys_cfg.get("connections", []) or []:
        system.disconnect_input(c["to"])
        system.connect(c["from"], c["to"])
    for i, exp in enumerate(sc.data.get("expect", []) or []):
        if "compare" in exp and not (sc.folder / exp["compare"]).is_file():
            problems.append(
                f"{sc.where('expect', i, 'compare')}: no scenario file '{exp['compare']}' (relative to {sc.folder})"
            )
    _add_disturbances(sc, system, h, problems)
    events = _events(sc, problems)
    t_end = t0 + duration
    _check_times(sc, t0, t_end, problems)
    _check_event_types(sc, system, problems)
    log_rate = float((sc.data.get("logging") or {}).get("rate", 100.0))
    log_off = log_rate == 0.0  # no record: nothing kept in memory or logged per block (KPIs unaffected)
    log_every = max(1, round(1.0 / (log_rate * h))) if not log_off else 0
    n_steps = round(duration / h)
    if abs(n_steps * h - duration) > 1e-9 * duration:
        problems.append(f"{sc.where('simulation', 'duration')}: {duration} s is not a multiple of the step {h} s")
    rate_given = "rate" in (sc.data.get("logging") or {})
    if not rate_given:
        log_rate = min(log_rate, 1.0 / h)  # the default 100 Hz, at most one record per base step
        log_every = max(1, round(1.0 / (log_rate * h)))
    if rate_given and log_rate > (1.0 + 1e-9) / h:
        problems.append(
            f"{sc.where('logging', 'rate')}: {log_rate:g} Hz is above the base rate {1.0 / h:g} Hz "
            f"(1 / simulation.step): the record holds at most one instant per step"
        )
    elif not log_off and n_steps > 1 and log_every >= n_steps and "rate" in (sc.data.get("logging") or {}):
        problems.append(
            f"{sc.where('logging', 'rate')}: {log_rate:g} Hz records only the first and the last "
            f"instant of a {duration:g} s run; give at least {2.0 / duration:g} Hz"
        )
    coupling = None
    try:
        coupling = coupling_options(sim.get("coupling"), where=sc.where("simulation", "coupling"))
    except errors.ScenarioError as exc:
        problems.extend(exc.problems)
    if problems:
        raise errors.ScenarioError(f"{sc.where()}: scenario '{sc.name}' cannot be set up", problems)
    try:
        master = Master(
            system,
            h,
            t0=t0,
            events=events,
            log_every=log_every,
            observers=defaults.observer_blocks(system),
            coupling=coupling,
        )
    except errors.CosimError as exc:
        raise errors.ScenarioError(f"{sc.where('system')}: {exc.message}", exc.problems) from exc
    n_rec = n_steps // log_every + 2 if log_every else 0
    size = n_rec * len(master.names) * 8
    if size > MAX_RECORD_BYTES:
        problems.append(
            f"{sc.where('simulation', 'duration')}: the record of this run would take "
            f"{size / 2**30:.3g} GiB "
            f"({n_rec} instants x {len(master.names)} signals x 8 bytes), above the limit of "
            f"{MAX_RECORD_BYTES / 2**30:g} GiB (cosim.scenario.assemble.MAX_RECORD_BYTES): shorten "
            "simulation.duration or lower logging.rate"
        )
    bonds, bad = plan_bonds(master, sc.data.get("bonds") or {}, lambda *keys: sc.where("bonds", *keys))
    problems.extend(bad)
    attach_bonds(master, bonds)
    _check_expectations(sc, master, t_end, problems)
    if problems:
        raise errors.ScenarioError(f"{sc.where()}: scenario '{sc.name}' cannot be set up", problems)
    return Assembly(sc, system, master, n_steps, h)


def _apply_seed(sc: Scenario, system: System) -> None:
    """The scenario's top-level ``seed``: the value of every FMU block's parameter named ``seed``
    that the scenario does not set itself (``parameters:`` or the block's own ``parameters``)."""
    seed = sc.data.get("seed")
    if seed is None:
        return
    for block in system.blocks.values():
        if not isinstance(block, FmuBlock) or "seed" in block.parameters:
            continue
        if any(v.name == "seed" and v.causality == "parameter" for v in block.info.description.modelVariables):
            block.parameters["seed"] = float(seed)


def _default_parameters(
    sc: Scenario,
    name: str,
    path: Path,
    pset: Mapping[str, Any],
) -> tuple[dict[str, float], Callable[[Block], list[str]]]:
    """A default block's scalar parameter values from the scenario, and a function that lists
    their problems once the block exists (unknown names, sizes, types), in the scenario's order."""
    if not pset:
        return {}, lambda block: []
    names = [v.name for v in inspect_fmu(path).description.modelVariables if v.causality == "parameter"]
    values: dict[str, float] = {}
    found: list[tuple[Any, dict[str, float] | str]] = []
    for p, (value, where) in pset.items():
        got = _expand_values(None, p, value, names)
        found.append((where, got))
        if not isinstance(got, str):
            values.update(got)

    def problems(block: Block) -> list[str]:
        out = []
        for where, got in found:
            if isinstance(got, str):
                out.append(f"{sc.where(*where)}: block '{name}': {got}")
            else:
                out.extend(f"{sc.where(*where)}: block '{name}': {m}" for m in _type_problems(block, got))
        return out

    return values, problems


def _unit_mapping(name: str, fmu: Path, raw: Mapping[str, Any] | None, replaced: Block | None) -> dict[str, PortMap]:
    """The scenario's mapping of a vendor FMU with the unit conversions to our ports folded in.

    Our ports' units are those of the FMU the block replaces (our contract); a new block has no
    ports of ours to convert to (its connections convert at set-up, :func:`ports.convert_connections`).
    """
    mapping = parse_mapping(raw, where=f"block '{name}' mapping")
    info = getattr(replaced, "info", None)
    try:
        vendor = inspect_fmu(fmu)
    except errors.FmuError:  # the block itself reports what is wrong with the file
        return mapping
    ours = units.variable_units(info.description) if info is not None else {}
    plan, problems = ports.plan_mapping(vendor, mapping, ours, name)
    if problems:
        raise errors.ScenarioError(f"block '{name}': units do not convert", problems)
    return plan


def _type_problems(block: Block, values: Mapping[str, float]) -> list[str]:
    """Values an FMU's Boolean or Integer variables cannot take (0.5 for a Boolean, 2.5 for an Integer)."""
    typ_of = getattr(block, "variable_type", None)
    out = []
    for name, v in values.items():
        typ = typ_of(name) if typ_of is not None else None
        if typ == "Boolean" and v not in (0.0, 1.0):
            out.append(f"'{name}' is a Boolean: give true/false (or 1/0), got {v!r}")
        elif typ in _INTEGER_TYPES and v != round(v):
            out.append(f"'{name}' is an {typ}: got {v!r}, not a whole number")
    return out


def _check_times(sc: Scenario, t0: float, t_end: float, problems: list[str]) -> None:
    """Events and disturbances must act within the run ``[t0, t0 + duration]``."""
    for i, ev in enumerate(sc.data.get("events", []) or []):
        if float(ev["at"]) > t_end + 1e-9:
            problems.append(
                f"{sc.where('events', i, 'at')}: event at {ev['at']:g} s is after the end of the run "
                f"({t_end:g} s = t0 + duration): it would never apply"
            )
    for i, d in enumerate(sc.data.get("disturbances", []) or []):
        if d["profile"] != "constant" and float(d.get("start", 0.0)) > t_end + 1e-9:
            problems.append(
                f"{sc.where('disturbances', i, 'start')}: disturbance starts at {d['start']:g} s, after "
                f"the end of the run ({t_end:g} s = t0 + duration): it would never act"
            )


def _check_event_types(sc: Scenario, system: System, problems: list[str]) -> None:
    for i, ev in enumerate(sc.data.get("events", []) or []):
        for target, value in ev["set"].items():
            try:
                bname, port = parse_port_ref(target)
            except errors.CosimError:
                continue
            block = system.blocks.get(bname)
            if block is None:
                continue
            scalars = resolve_ports(block.inputs, port) or [port]
            vals = _vector(value)
            if vals.size not in (1, len(scalars)):
                continue
            vals = np.broadcast_to(vals, (len(scalars),))
            problems.extend(
                f"{sc.where('events', i, 'set', target)}: block '{bname}': {m}"
                for m in _type_problems(block, dict(zip(scalars, map(float, vals))))
            )


def _check_expectations(sc: Scenario, master: Master, t_end: float, problems: list[str]) -> None:
    """Every ``expect:`` names a recorded signal and a KPI the registered KPI sets compute."""
    from cosim.master import Result
    from cosim.observe.kpi import compute_kpis, kpi_names

    exps = sc.data.get("expect", []) or []
    if not exps:
        return
    probe = Result(master.names, np.array([master.t0, t_end]), np.zeros((2, len(master.names))))
    kpis: dict[str, Any] | None = None
    if kpi_names():
        try:
            kpis = {"run_id": "", **compute_kpis(probe)}
        except Exception:  # noqa: BLE001 - a KPI set that cannot take a zero record: KPI names unchecked
            kpis = None
    if kpis is not None and bonds_of(master):  # the run's recorder measures them (cosim.observe.bonds)
        kpis["bonds"] = {b.name: dict.fromkeys(BOND_KPIS, 0.0) for b in bonds_of(master)}
    for i, e in enumerate(exps):
        if "signal" in e and master.log_every == 0:
            problems.append(
                f"{sc.where('expect', i, 'signal')}: a signal expectation needs the record, and "
                "logging.rate is 0 (no record); log at a rate, or bound a KPI instead"
            )
        elif "signal" in e and e["signal"] not in probe:
            problems.append(
                f"{sc.where('expect', i, 'signal')}: no signal '{e['signal']}' in the record "
                "(signals are 'block.port' of the system's blocks)"
            )
        if "kpi" in e and kpis is not None:
            node: Any = kpis
            for part in str(e["kpi"]).split("."):
                node = node.get(part, _MISSING) if isinstance(node, Mapping) else _MISSING
            if node is _MISSING:
                problems.append(
                    f"{sc.where('expect', i, 'kpi')}: no KPI '{e['kpi']}' (kpis.json has: "
                    f"{', '.join(sorted(_kpi_paths(kpis)))})"
                )


_MISSING = object()


def _kpi_paths(kpis: Mapping[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k, v in kpis.items():
        if isinstance(v, Mapping) and v:
            out.extend(_kpi_paths(v, f"{prefix}{k}."))
        else:
            out.append(f"{prefix}{k}")
    return out


def missing_requirements(names: list[str]) -> list[str]:
    """The distributions among ``names`` that are not installed."""
    out = []
    for n in names:
        try:
            metadata.distribution(n)
        except metadata.PackageNotFoundError:
            out.append(n)
    return out


def _dist_key(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def extras_providing(names: list[str]) -> list[str]:
    """``dist[extra]`` of each installed distribution whose optional extra requires every one of ``names``
    (read from the distributions' metadata; an application names its extras, the engine does not).

    Examples
    --------
    >>> extras_providing([])
    []
    """
    if not names:
        return []
    want = {_dist_key(n) for n in names}
    found = []
    for dist in metadata.distributions():
        by_extra: dict[str, set[str]] = {}
        for req in dist.requires or ():
            m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*).*;.*extra\s*==\s*[\"']([^\"']+)[\"']", req)
            if m:
                by_extra.setdefault(m[2], set()).add(_dist_key(m[1]))
        found += [f"{dist.metadata['Name']}[{x}]" for x, reqs in sorted(by_extra.items()) if want <= reqs]
    return sorted(set(found))


def resolve_fmu_path(spec: str, folder: Path, build_dir: Path | None = None) -> Path:
    """``project:NAME`` (one of our FMUs, built on demand), ``dist:PACKAGE/PATH`` (a file a
    Python distribution installs) or a path relative to ``folder``.

    Examples
    --------
    >>> resolve_fmu_path("plant.fmu", Path("/s")).as_posix()
    '/s/plant.fmu'
    """
    if spec.startswith("project:"):
        return plugins.default_system().project_fmu(spec[len("project:") :], build_dir)
    if spec.startswith("dist:"):
        dist, _, rel = spec[5:].partition("/")
        try:
            d = metadata.distribution(dist)
        except metadata.PackageNotFoundError:
            raise errors.ScenarioError(f"'{spec}': package '{dist}' is not installed (pip install {dist})") from None
        path = Path(str(d.locate_file(rel)))
        if not path.is_file():
            raise errors.ScenarioError(f"'{spec}': package '{dist}' has no file '{rel}'")
        return path
    p = Path(spec)
    return p if p.is_absolute() else folder / p


def _block_parameters(
    sc: Scenario, name: str, cfg: Mapping[str, Any], extra: Mapping[str, Any], fmu: Path
) -> tuple[dict[str, float], list[str]]:
    values: dict[str, float] = {}
    bad: list[str] = []
    raw = {p: (v, ("system", "blocks", name, "parameters", p)) for p, v in (cfg.get("parameters") or {}).items()}
    raw.update(extra)
    for p, (v, _) in raw.items():
        vec = _vector(v)
        if vec.size == 1:
            values[p] = float(vec[0])
        else:
            values.update({f"{p}[{i}]": float(x) for i, x in enumerate(vec, start=1)})
    return values, bad


def _add_disturbances(sc: Scenario, system: System, h: float, problems: list[str]) -> None:
    per_port: dict[str, list[Callable[[float], np.ndarray]]] = {}
    sizes: dict[str, int] = {}
    aliases = plugins.default_system().DISTURBANCE_PORTS
    for i, d in enumerate(sc.data.get("disturbances", []) or []):
        where = sc.where("disturbances", i)
        port = d.get("port") or aliases.get(d["body"])
        if port is None:
            problems.append(
                f"{where}: the default system names no body '{d['body']}' "
                f"(known: {', '.join(aliases) or 'none'}); give 'port: block.input'"
            )
            continue
        bname, pname = parse_port_ref(port)
        block = system.blocks.get(bname)
        scalars = resolve_ports(block.inputs, pname) if block is not None else None
        if scalars is None:
            problems.append(f"{where}: no input '{port}' to disturb")
            continue
        value = _vector(d["value"])
        if value.size != len(scalars):
            problems.append(f"{where}: '{port}' has {len(scalars)} elements, value has {value.size}")
            continue
        per_port.setdefault(port, []).append(
            profile_function(d["profile"], value, float(d.get("start", 0.0)), d.get("duration"))
        )
        sizes[port] = len(scalars)
    for port, fns in per_port.items():
        bname, pname = parse_port_ref(port)
        src = f"disturbance_{bname}_{pname}"

        def total(t: float, u: Any, fns: list[Callable[[float], np.ndarray]] = fns) -> dict[str, Any]:
            return {"value": sum(f(t) for f in fns)}

        system.add(FunctionBlock(src, h, {}, {"value": sizes[port]}, total))
        system.disconnect_input(port)
        system.connect(f"{src}.value", port)


def _events(sc: Scenario, problems: list[str]) -> list[Event]:
    events = []
    for ev in sc.data.get("events", []) or []:
        for target, value in ev["set"].items():
            events.append(Event(float(ev["at"]), target, value))
    return events
