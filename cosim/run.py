"""Running a scenario end to end: assemble, step, log to MCAP, write kpis.json and timing.json."""

from __future__ import annotations

import json
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmpy
import numpy as np

from . import control, defaults, errors
from .assemble import Assembly, assemble
from .expect import Outcome, evaluate
from .kpi import compute_kpis
from .master import Result
from .mcaplog import McapLogger
from .scenario import Scenario, load_scenario
from .scene import SceneChannel

__all__ = ["RunOutcome", "run_scenario", "validate_scenarios", "write_json"]


@dataclass
class RunOutcome:
    """What a run produced: the record, the KPIs, the expectations' outcomes, the files written."""

    result: Result
    kpis: dict[str, Any]
    expectations: list[Outcome] = field(default_factory=list)
    files: dict[str, Path] = field(default_factory=dict)
    #: The set-up log (unit conversions and notes, also on ``/cosim/log`` in ``run.mcap``).
    setup_log: list[str] = field(default_factory=list)
    #: How the system was mapped (an SSP's unit conversions and undriven system inputs).
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.result.status in ("ok", "terminated") and all(o.passed for o in self.expectations)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as canonical JSON (sorted keys, fixed indent): same data, same bytes."""
    path.write_text(json.dumps(data, sort_keys=True, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def _setup() -> None:
    defaults.register_builtin_controllers()
    control.register_laws()
    defaults.register_builtin_kpis()


def validate_scenarios(paths: list[str | Path], build_dir: Path | None = None) -> dict[str, list[str]]:
    """Validate each file (schema, then the system it sets up, without running); problems per file.

    Each FMU block is instantiated once and freed (:meth:`~cosim.fmu_block.FmuBlock.probe`), so a
    binary that will not load, a GUID or instantiationToken the binary does not accept, or an
    instantiation that returns NULL is found here rather than at ``t = 0`` of a run.

    SSP systems (``.ssp``, ``.ssd``) are read and mapped as ``run`` would.
    """
    _setup()
    found: dict[str, list[str]] = {}
    for p in paths:
        try:
            if Path(p).suffix.lower() in (".ssp", ".ssd"):
                from .ssp_system import assemble_ssp

                asm = assemble_ssp(p)
            else:
                asm = assemble(load_scenario(p), build_dir)
        except errors.CosimError as exc:
            found[str(p)] = exc.problems or [exc.message]
            continue
        problems = []
        for name, block in asm.system.blocks.items():
            probe = getattr(block, "probe", None)
            if probe is None:
                continue
            try:
                probe()
            except errors.CosimError as exc:
                problems.append(f"block '{name}': {exc}")
        found[str(p)] = problems
    return found


def _compared_run(path: Path, build_dir: Path | None) -> tuple[Result, dict[str, Any]]:
    """Run the scenario an expectation compares with (``compare:``): record and KPIs, no files."""
    asm = assemble(load_scenario(path), build_dir)
    result = asm.master.run(n_steps=asm.n_steps)
    return result, compute_kpis(result)


def _scene(asm: Assembly) -> list[Any]:
    """The 3-D scene channel when the system has our plant (lengths from its parameters)."""
    plant = asm.system.blocks.get("plant")
    info = getattr(plant, "info", None)
    if info is None:
        return []
    params = {v.name: float(v.start) for v in info.description.modelVariables
              if v.causality == "parameter" and v.type in ("Real", "Float64") and v.start is not None}
    params.update(getattr(plant, "parameters", {}))
    ch = SceneChannel.for_names(asm.master.names, params)
    return [ch] if ch is not None else []


def run_scenario(
    scenario: str | Path | Scenario,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    build_dir: Path | None = None,
    plots: bool = False,
    step: float | None = None,
    duration: float | None = None,
) -> RunOutcome:
    """Run ``scenario`` and write ``run.mcap``, ``kpis.json`` and ``timing.json`` into ``out_dir``
    (and ``plots.png`` when ``plots``).

    ``scenario`` may also be an SSP system (``.ssp`` or ``.ssd``, see :mod:`cosim.ssp`); ``step``
    and ``duration`` override its base step and its ``DefaultExperiment`` (they apply to SSP
    systems only; a scenario file sets its own).

    A run that a block ends by requesting termination (status ``terminated``, the block named in
    ``kpis.json``) is a normal end: every file is written and the expectations are checked on what
    was simulated. The MCAP file is finalized whatever ends the run; on a failure during the run (FMU error, NaN,
    Ctrl-C) ``kpis.json`` and ``timing.json`` are written too, with the status and the error, and
    the exception is re-raised with the outcome attached as ``exc.outcome``.

    Raises
    ------
    ScenarioError
        The scenario is invalid or cannot be set up (nothing is run; no file is written).
    CosimError, KeyboardInterrupt
        The run failed or was interrupted (the files are written first).
    """
    _setup()
    asm: Assembly
    if not isinstance(scenario, Scenario) and Path(scenario).suffix.lower() in (".ssp", ".ssd"):
        from .ssp_system import assemble_ssp

        asm = assemble_ssp(scenario, step=step, duration=duration)
        sc = asm.scenario
    else:
        if step is not None or duration is not None:
            raise errors.ScenarioError(f"{scenario}: step and duration overrides apply to SSP systems only; "
                                       "a scenario sets them under simulation:")
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        asm = assemble(sc, build_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {"mcap": out / "run.mcap", "kpis": out / "kpis.json", "timing": out / "timing.json"}
    log_cfg = sc.data.get("logging") or {}
    logger = McapLogger(files["mcap"], asm.master.names, log_cfg.get("blocks"), extra=_scene(asm),
                        metadata={"name": sc.name, "file": str(sc.path or ""), "step": repr(asm.step),
                                  "duration": repr(sc.data["simulation"]["duration"])},
                        setup_log=asm.master.setup_log, t0=asm.master.t0)
    asm.master.listeners.append(logger)
    failure: BaseException | None = None
    try:
        result = asm.master.run(n_steps=asm.n_steps, progress=progress)
    except BaseException as exc:  # the record and the files are kept for every kind of end
        failure = exc
        result = getattr(exc, "result", None)
        if result is None:
            result = Result(asm.master.names, np.empty(0), np.empty((0, len(asm.master.names))), status="error")
        logger.close(result.status if result.status != "ok" else "error", str(exc))
    kpis = compute_kpis(result)
    outcomes = (evaluate(sc.data.get("expect", []) or [], result, kpis, folder=sc.folder,
                         runner=lambda p: _compared_run(p, build_dir)) if failure is None else [])
    write_json(files["kpis"], kpis)
    timing = result.timing.as_dict()
    timing.update({"scenario": sc.name, "base_step_s": asm.step, "status": result.status,
                   "terminated": result.terminated,
                   "blocks": {n: {"step_s": b.step_size, "ratio": asm.master.ratio[n]} for n, b in asm.system.blocks.items()},
                   "host": {"python": platform.python_version(), "fmpy": fmpy.__version__, "machine": platform.machine()}})
    write_json(files["timing"], {k: (None if isinstance(v, float) and v != v else v) for k, v in timing.items()})
    if plots:
        from .plots import plot_run

        png = plot_run(result, out / "plots.png", f"{sc.name}: {sc.data.get('description', '')}")
        if png is not None:
            files["plots"] = png
    outcome = RunOutcome(result, kpis, outcomes, files, list(asm.master.setup_log), list(asm.notes))
    if failure is not None:
        try:
            failure.outcome = outcome  # type: ignore[attr-defined]
        except AttributeError:
            pass
        raise failure
    return outcome
