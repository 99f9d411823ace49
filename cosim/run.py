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

    @property
    def ok(self) -> bool:
        return self.result.status == "ok" and all(o.passed for o in self.expectations)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as canonical JSON (sorted keys, fixed indent): same data, same bytes."""
    path.write_text(json.dumps(data, sort_keys=True, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def _setup() -> None:
    defaults.register_builtin_controllers()
    control.register_laws()
    defaults.register_builtin_kpis()


def validate_scenarios(paths: list[str | Path], build_dir: Path | None = None) -> dict[str, list[str]]:
    """Validate each file (schema, then the system it sets up, without running); problems per file."""
    _setup()
    found: dict[str, list[str]] = {}
    for p in paths:
        try:
            assemble(load_scenario(p), build_dir)
            found[str(p)] = []
        except errors.CosimError as exc:
            found[str(p)] = exc.problems or [exc.message]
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
) -> RunOutcome:
    """Run ``scenario`` and write ``run.mcap``, ``kpis.json`` and ``timing.json`` into ``out_dir``
    (and ``plots.png`` when ``plots``).

    The MCAP file is finalized whatever ends the run; on a failure during the run (FMU error, NaN,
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
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    asm: Assembly = assemble(sc, build_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {"mcap": out / "run.mcap", "kpis": out / "kpis.json", "timing": out / "timing.json"}
    log_cfg = sc.data.get("logging") or {}
    logger = McapLogger(files["mcap"], asm.master.names, log_cfg.get("blocks"), extra=_scene(asm),
                        metadata={"name": sc.name, "file": str(sc.path or ""), "step": repr(asm.step),
                                  "duration": repr(sc.data["simulation"]["duration"])})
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
                   "blocks": {n: {"step_s": b.step_size, "ratio": asm.master.ratio[n]} for n, b in asm.system.blocks.items()},
                   "host": {"python": platform.python_version(), "fmpy": fmpy.__version__, "machine": platform.machine()}})
    write_json(files["timing"], {k: (None if isinstance(v, float) and v != v else v) for k, v in timing.items()})
    if plots:
        from .plots import plot_run

        png = plot_run(result, out / "plots.png", f"{sc.name}: {sc.data.get('description', '')}")
        if png is not None:
            files["plots"] = png
    outcome = RunOutcome(result, kpis, outcomes, files)
    if failure is not None:
        try:
            failure.outcome = outcome  # type: ignore[attr-defined]
        except AttributeError:
            pass
        raise failure
    return outcome
