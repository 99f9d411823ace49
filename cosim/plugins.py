"""What an application built on the engine declares to it: entry points, read once per process.

The engine knows no plant and no controller. An installed package (ours is :mod:`slungload`,
pyproject.toml) declares its built-ins under these entry-point groups, and the engine finds them
here, so nothing needs a set-up call before a run:

=====================  ================================================================
group                  each entry
=====================  ================================================================
``slungload.controllers``  a controller factory (:class:`cosim.scenario.registry.ControllerFactory`)
``slungload.kpis``     a KPI set ``fn(result) -> dict | None`` (:mod:`cosim.observe.kpi`)
``slungload.blocks``   a signal block factory ``fn(name, step, options) -> Block`` (:mod:`cosim.scenario.signals`)
``slungload.system``   ``default``: the default system (:class:`DefaultSystem`)
``slungload.channels`` ``fn(assembly) -> [channel]``: derived MCAP channels (a 3-D scene)
``slungload.plots``    ``run``: ``fn(result, fh, title, metadata=..., scenario=..., kpis=...)`` writes plots.png
``slungload.limits``   ``linear``: a sweep's stability limit by linear analysis (:mod:`cosim.sweep`)
``slungload.commands`` ``fn(subparsers)``: adds the application's subcommands to ``slungload``
=====================  ================================================================

A name registered in-process (``register_controller``, ``register_kpis``,
``register_block_type``) wins over an entry point of the same name.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any, Protocol

from cosim import errors

__all__ = [
    "GROUPS",
    "entry_points",
    "load",
    "load_one",
    "DefaultSystem",
    "NoDefaultSystem",
    "default_system",
    "default_scenario",
]

#: The entry-point groups the engine reads (see the module docstring).
GROUPS = (
    "slungload.controllers",
    "slungload.kpis",
    "slungload.blocks",
    "slungload.system",
    "slungload.channels",
    "slungload.plots",
    "slungload.limits",
    "slungload.commands",
)


def entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    """The entry points of ``group`` by name (the first installed distribution's wins)."""
    out: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=group):
        out.setdefault(ep.name, ep)
    return out


@functools.cache
def load_one(group: str, name: str) -> Any:
    """The object entry point ``name`` of ``group`` names, imported once; ``None`` when not declared.

    Raises
    ------
    CosimError
        The entry point is declared but its object cannot be imported (a broken installation).
    """
    ep = entry_points(group).get(name)
    if ep is None:
        return None
    try:
        return ep.load()
    except (ImportError, AttributeError) as exc:
        raise errors.CosimError(
            f"entry point '{name}' of group '{group}' ({ep.value}) cannot be loaded: {type(exc).__name__}: {exc}"
        ) from exc


def load(group: str) -> dict[str, Any]:
    """Every object declared under ``group``, by name, sorted."""
    return {n: load_one(group, n) for n in sorted(entry_points(group))}


class DefaultSystem(Protocol):
    """The blocks a scenario gets without naming them, and how they are wired by port names.

    Our application's is :mod:`slungload.defaults` (the plant, actuator and estimator FMUs).
    """

    #: ``{block: communication step (s)}`` of each default block.
    DEFAULT_STEPS: Mapping[str, float]
    #: ``{block: FMU name}`` given to :meth:`project_fmu`.
    DEFAULT_FMUS: Mapping[str, str]
    #: ``disturbances[].body`` aliases: ``{alias: "block.port"}``.
    DISTURBANCE_PORTS: Mapping[str, str]
    #: ``initial_state`` keys: ``{key: "block.parameter"}``.
    INITIAL_STATE: Mapping[str, str]
    #: The scenario ``slungload run`` (and a sweep's ``base: default``) runs when given none
    #: (``None``: there is none).
    DEFAULT_SCENARIO: Path | None
    #: Optional: top-level scenario sections the application owns, ``{key: JSON schema}``
    #: (:func:`cosim.scenario.schema.scenario_schema` adds them to the core keys).
    SCENARIO_SECTIONS: Mapping[str, Mapping[str, Any]]

    #: ``project_fmu(name, build_dir=None) -> Path``: the path of FMU ``name`` (``project:NAME``
    #: in a scenario), built if needed. An attribute rather than a method: a sweep worker pins it
    #: to one build per process (:func:`cosim.sweep.execute.prepare_worker`).
    project_fmu: Callable[..., Path]

    def default_block_names(self) -> list[str]:
        """The default blocks this installation can provide."""
        ...

    def wire_default(self, system: Any, feedback: str = "true_state") -> None:
        """Connect the blocks of ``system`` by port names (``system.feedback``)."""
        ...

    def observer_blocks(self, system: Any) -> list[str]:
        """Blocks whose failure must not end the run (nothing reads them)."""
        ...


def _no_project_fmu(name: str, build_dir: Path | None = None) -> Path:
    raise errors.FmuError(
        f"'project:{name}': no installed application provides project FMUs "
        "(entry point 'default' of group 'slungload.system')"
    )


class NoDefaultSystem:
    """The default system when no application declares one: no blocks, no wiring."""

    DEFAULT_STEPS: Mapping[str, float] = {}
    DEFAULT_FMUS: Mapping[str, str] = {}
    DISTURBANCE_PORTS: Mapping[str, str] = {}
    INITIAL_STATE: Mapping[str, str] = {}
    DEFAULT_SCENARIO: Path | None = None
    SCENARIO_SECTIONS: Mapping[str, Mapping[str, Any]] = {}

    def __init__(self) -> None:
        self.project_fmu: Callable[..., Path] = _no_project_fmu

    @staticmethod
    def default_block_names() -> list[str]:
        return []

    @staticmethod
    def wire_default(system: Any, feedback: str = "true_state") -> None:
        if feedback != "true_state":
            raise errors.ScenarioError(f"feedback '{feedback}' needs a default system, and none is installed")

    @staticmethod
    def observer_blocks(system: Any) -> list[str]:
        return []


def default_system() -> DefaultSystem:
    """The application's default system (entry point ``default`` of ``slungload.system``), or
    :class:`NoDefaultSystem`."""
    found = load_one("slungload.system", "default")
    return found if found is not None else NoDefaultSystem()


def default_scenario() -> Path:
    """The default system's default scenario (``slungload run`` without a file).

    Raises
    ------
    ScenarioError
        No installed application declares one: give a scenario file.
    """
    path = getattr(default_system(), "DEFAULT_SCENARIO", None)
    if path is None:
        raise errors.ScenarioError(
            "no default scenario: no installed application declares one "
            "(entry point 'default' of group 'slungload.system'); give a scenario file"
        )
    return Path(path)
