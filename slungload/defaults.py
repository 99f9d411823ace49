"""The default system of slungload: our FMUs (built on demand) wired by the names of the FMU contract.

The engine finds this module as the entry point ``default`` of the group ``cosim.system``
(:class:`cosim.plugins.DefaultSystem`); the controller ``none`` is declared under
``cosim.controllers``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cosim import errors
from cosim.blocks import Block, FunctionBlock
from cosim.system import System, resolve_ports
from fmus.plant.contract import WIND_INPUTS, WRENCH  # the wrench a controller commands

from .paper import PAPER_SCHEMA

__all__ = [
    "DEFAULT_SCENARIO",
    "DEFAULT_STEPS",
    "DEFAULT_FMUS",
    "DISTURBANCE_PORTS",
    "WRENCH",
    "project_fmu",
    "default_block_names",
    "wire_default",
    "INITIAL_STATE",
    "SCENARIO_SECTIONS",
    "SCENARIO_ENUMS",
    "zero_controller",
    "observer_blocks",
]

#: The scenario ``slungload run`` runs when given none (scenario 2 of the paper, composite law).
DEFAULT_SCENARIO = Path(__file__).with_name("default_scenario.yaml")
#: Communication step of each of our FMUs in the default system (seconds), kept when it is a
#: whole multiple of ``simulation.step``; else the block follows ``simulation.step``
#: (:func:`cosim.scenario.assemble.block_step`).
DEFAULT_STEPS = {"plant": 1e-3, "actuator": 1e-3, "estimator": 1e-3}
#: Which of our FMUs each default block is (a scenario swaps a block's FMU to change it,
#: e.g. ``actuator`` to the omnidirectional ``actuator_omni8``).
DEFAULT_FMUS = {"plant": "plant", "actuator": "actuator_planar6", "estimator": "estimator"}
#: ``disturbances[].body`` aliases (``on`` would read as a YAML 1.1 boolean).
DISTURBANCE_PORTS = {body: f"plant.{port}" for body, port in WIND_INPUTS.items()}
#: ``initial_state`` keys: the plant's start values.
INITIAL_STATE = {"q": "plant.q_start", "qd": "plant.qd_start"}
#: Top-level scenario sections the application owns, with their schemas (``paper:``: the report's).
SCENARIO_SECTIONS = {"paper": PAPER_SCHEMA}
_MEASUREMENTS = ("v_platform_body", "euler_platform", "imu_load_acc", "imu_load_gyro")
_FEEDBACK = {
    "true_state": {"q": "plant.q", "qd": "plant.qd"},
    "estimator": {"q": "estimator.q_hat", "qd": "estimator.qd_hat"},
}
#: Our words for the engine's open scenario keys: the controller's feedback (the first is the
#: default) and a disturbance's ``kind`` (a label: the wind on a body, or any signal on a port).
SCENARIO_ENUMS = {"system.feedback": list(_FEEDBACK), "disturbances.kind": ["wind", "signal"]}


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


def wire_default(system: System, feedback: str | None = None) -> None:
    """Connect plant, actuator, estimator and controller by the names of the contract.

    Only connections whose two ends exist are made, so any subset of the default blocks works.
    The controller's ``q``/``qd`` come from the plant (``true_state``) or the estimator; its other
    inputs come from a same-named output of the plant, actuator or estimator. ``feedback`` not
    given (``None``) is ``true_state``.
    """
    feedback = "true_state" if feedback is None else feedback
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


def zero_controller(name: str, step: float, gains: Mapping[str, Any], nominal: Mapping[str, Any]) -> Block:
    """No control: the wrench is zero (the uncontrolled swing)."""
    if gains:
        raise ValueError(f"controller 'none' takes no gains, got {sorted(gains)}")
    return FunctionBlock(name, step, {}, {w: 1 for w in WRENCH}, lambda t, u: {})
