"""What an application built on the engine declares to it: entry points, read once per process.

The engine knows no plant and no controller. An installed package (ours is :mod:`slungload`,
pyproject.toml) declares its built-ins under these entry-point groups, and the engine finds them
here, so nothing needs a set-up call before a run:

=====================  ================================================================
group                  each entry
=====================  ================================================================
``cosim.controllers``  a controller factory (:class:`cosim.scenario.registry.ControllerFactory`)
``cosim.kpis``         a KPI set ``fn(result) -> dict | None`` (:mod:`cosim.observe.kpi`)
``cosim.blocks``       a signal block factory ``fn(name, step, options) -> Block`` (:mod:`cosim.scenario.signals`)
``cosim.system``       ``default``: the default system (:class:`DefaultSystem`)
``cosim.channels``     ``fn(assembly) -> [channel]``: derived MCAP channels (a 3-D scene)
``cosim.plots``        ``run``: ``fn(result, fh, title, metadata=..., scenario=..., kpis=...)`` writes plots.png
``cosim.limits``       ``linear``: a sweep's stability limit by linear analysis (:mod:`cosim.sweep`)
``cosim.commands``     ``fn(subparsers)``: adds the application's subcommands to the command line
=====================  ================================================================

The groups were named ``slungload.*`` in 0.1.0: entries declared under an old name are still
found, and an old name asked for reads the new group, for one release (:data:`OLD_GROUPS`); an
entry under the new name wins.

A name registered in-process (``register_controller``, ``register_kpis``,
``register_block_type``) wins over an entry point of the same name.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any, Protocol

from cosim import errors

__all__ = [
    "GROUPS",
    "OLD_GROUPS",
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
    "cosim.controllers",
    "cosim.kpis",
    "cosim.blocks",
    "cosim.system",
    "cosim.channels",
    "cosim.plots",
    "cosim.limits",
    "cosim.commands",
)
#: ``{group: its name in 0.1.0}``, still read (after the new name) until the next release.
OLD_GROUPS = {g: "slungload." + g.partition(".")[2] for g in GROUPS}
_NEW_GROUPS = {old: new for new, old in OLD_GROUPS.items()}


def entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    """The entry points of ``group`` by name: the first installed distribution's wins, and one
    declared under the group's old name (:data:`OLD_GROUPS`) only where the new name has none.

    Examples
    --------
    >>> entry_points("slungload.system") == entry_points("cosim.system")  # an old name reads the new group
    True
    """
    group = _NEW_GROUPS.get(group, group)
    out: dict[str, metadata.EntryPoint] = {}
    for name in (group, OLD_GROUPS.get(group)):
        for ep in metadata.entry_points(group=name) if name else ():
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
    #: Optional: the values of the engine's open scenario keys (:data:`cosim.scenario.schema.OPEN_KEYS`:
    #: ``system.feedback``, ``disturbances.kind``), ``{key: [value, ...]}``; a key not given takes
    #: any string.
    SCENARIO_ENUMS: Mapping[str, Sequence[str]]

    #: ``project_fmu(name, build_dir=None) -> Path``: the path of FMU ``name`` (``project:NAME``
    #: in a scenario), built if needed. An attribute rather than a method: a sweep worker pins it
    #: to one build per process (:func:`cosim.sweep.execute.prepare_worker`).
    project_fmu: Callable[..., Path]

    def default_block_names(self) -> list[str]:
        """The default blocks this installation can provide."""
        ...

    def wire_default(self, system: Any, feedback: str | None = None) -> None:
        """Connect the blocks of ``system`` by port names; ``feedback`` is the scenario's
        ``system.feedback`` (``None``: not given, the default system's own choice)."""
        ...

    def observer_blocks(self, system: Any) -> list[str]:
        """Blocks whose failure must not end the run (nothing reads them)."""
        ...


def _no_project_fmu(name: str, build_dir: Path | None = None) -> Path:
    raise errors.FmuError(
        f"'project:{name}': no installed application provides project FMUs "
        "(entry point 'default' of group 'cosim.system')"
    )


class NoDefaultSystem:
    """The default system when no application declares one: no blocks, no wiring."""

    DEFAULT_STEPS: Mapping[str, float] = {}
    DEFAULT_FMUS: Mapping[str, str] = {}
    DISTURBANCE_PORTS: Mapping[str, str] = {}
    INITIAL_STATE: Mapping[str, str] = {}
    DEFAULT_SCENARIO: Path | None = None
    SCENARIO_SECTIONS: Mapping[str, Mapping[str, Any]] = {}
    SCENARIO_ENUMS: Mapping[str, Sequence[str]] = {}

    def __init__(self) -> None:
        self.project_fmu: Callable[..., Path] = _no_project_fmu

    @staticmethod
    def default_block_names() -> list[str]:
        return []

    @staticmethod
    def wire_default(system: Any, feedback: str | None = None) -> None:
        if feedback is not None:
            raise errors.ScenarioError(f"feedback '{feedback}' needs a default system, and none is installed")

    @staticmethod
    def observer_blocks(system: Any) -> list[str]:
        return []


def default_system() -> DefaultSystem:
    """The application's default system (entry point ``default`` of ``cosim.system``), or
    :class:`NoDefaultSystem`."""
    found = load_one("cosim.system", "default")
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
            "(entry point 'default' of group 'cosim.system'); give a scenario file"
        )
    return Path(path)
