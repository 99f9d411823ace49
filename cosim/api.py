"""The front door in Python: a system wired by matching port names, simulated in one call.

Examples
--------
A ramp ``u`` drives the gain's input ``u`` (same name: connected by name); the gain's ``y``
reaches the offset's ``x`` by an explicit connection.

>>> from cosim import FunctionBlock, interconnect, simulate
>>> ramp = FunctionBlock("ramp", 0.1, {}, {"u": 1}, lambda t, inp: {"u": t})
>>> gain = FunctionBlock("gain", 0.1, {"u": 1}, {"y": 1}, lambda t, inp: {"y": 2.0 * inp["u"]})
>>> offset = FunctionBlock("offset", 0.1, {"x": 1}, {"z": 1}, lambda t, inp: {"z": inp["x"] + 1.0})
>>> system = interconnect([ramp, gain, offset], connections=[("gain.y", "offset.x")])
>>> [str(w) for w in system.wires()]
['gain.y -> offset.x', 'ramp.u -> gain.u']
>>> simulate(system, duration=0.3)["offset.z"].round(12).tolist()
[1.0, 1.2, 1.4, 1.6]
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from cosim import errors
from cosim.blocks import Block, split_index
from cosim.master import Event, Master, Result
from cosim.system import System

__all__ = ["interconnect", "simulate", "simulate_scenario"]


def _bases(ports: Iterable[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for p in ports:
        base = split_index(p)[0]
        out[base] = out.get(base, 0) + 1
    return out


def interconnect(
    blocks: Iterable[Block], connections: Iterable[tuple[str, str]] = (), *, by_name: bool = True
) -> System:
    """A :class:`~cosim.system.System` of ``blocks``: explicit ``connections`` (``("a.y", "b.u")``),
    then every other input connected to the one output of the same name and size (as
    python-control's ``interconnect`` connects signals of the same name).

    An input driven explicitly is not matched by name. An input whose name two blocks output
    is ambiguous: an error lists every such input (connect it explicitly). An input no block
    outputs stays unconnected (it holds its start value). ``by_name=False`` makes only the
    explicit connections.

    Raises
    ------
    WiringError
        Ambiguous names, or (when the wires are checked) unknown ports and size mismatches.

    Examples
    --------
    >>> from cosim.blocks import FunctionBlock
    >>> a = FunctionBlock("a", 0.1, {}, {"w": 2}, lambda t, u: {"w": [t, t]})
    >>> b = FunctionBlock("b", 0.1, {"w": 2}, {}, lambda t, u: {})
    >>> [str(w) for w in interconnect([a, b]).wires()]
    ['a.w[1] -> b.w[1]', 'a.w[2] -> b.w[2]']
    """
    system = System(blocks)
    explicit = list(connections)
    for src, dst in explicit:
        system.connect(src, dst)
    if by_name:
        driven_bases = {(d.partition(".")[0], split_index(d.partition(".")[2])[0]) for _, d in explicit}
        producers: dict[str, list[tuple[str, int]]] = {}
        for name, block in system.blocks.items():
            for base, size in _bases(block.outputs).items():
                producers.setdefault(base, []).append((name, size))
        problems = []
        for name, block in system.blocks.items():
            for base, size in _bases(block.inputs).items():
                if (name, base) in driven_bases:
                    continue
                found = [(b, n) for b, n in producers.get(base, []) if b != name]
                if len(found) > 1:
                    problems.append(
                        f"input '{name}.{base}' matches the outputs of "
                        f"{', '.join(repr(b) for b, _ in found)}: connect it explicitly"
                    )
                elif found and found[0][1] == size:
                    system.connect(f"{found[0][0]}.{base}", f"{name}.{base}")
        if problems:
            raise errors.WiringError("ambiguous connections by name", problems)
    system.wires()  # every port and size checked now, all problems at once
    return system


def simulate(
    system: System | Iterable[Block],
    duration: float,
    step: float | None = None,
    *,
    connections: Iterable[tuple[str, str]] = (),
    t0: float = 0.0,
    events: Iterable[Event | tuple[float, str, Any]] = (),
    log_every: int = 1,
    observers: Iterable[str] = (),
) -> Result:
    """Run ``system`` (or blocks, wired by :func:`interconnect` with ``connections``) for ``duration`` s.

    ``step`` is the base step (default: the smallest block step; every block step must be a
    whole multiple of it); ``events`` are :class:`~cosim.master.Event` or ``(time, "block.port",
    value)``. Returns the record (:class:`~cosim.master.Result`: ``result["block.port"]``).

    Examples
    --------
    >>> from cosim.blocks import FunctionBlock
    >>> clock = FunctionBlock("clock", 0.1, {}, {"t": 1}, lambda t, u: {"t": t})
    >>> simulate([clock], duration=0.3)["clock.t"].round(12).tolist()
    [0.0, 0.1, 0.2, 0.3]
    """
    if not isinstance(system, System):
        system = interconnect(system, connections)
    elif connections:
        for src, dst in connections:
            system.connect(src, dst)
    if not system.blocks:
        raise errors.WiringError("the system has no blocks")
    h = float(step) if step is not None else min(float(b.step_size) for b in system.blocks.values())
    evs = [e if isinstance(e, Event) else Event(float(e[0]), str(e[1]), e[2]) for e in events]
    master = Master(system, h, t0=t0, events=evs, log_every=log_every, observers=observers)
    return master.run(duration=duration)


def simulate_scenario(scenario: str | Path | Mapping[str, Any], out_dir: str | Path, **options: Any) -> Any:
    """Run a scenario (a file, or a scenario document as a mapping) into ``out_dir``.

    The same as ``slungload run`` (:func:`cosim.run.runner.run_scenario`, whose keyword ``options``
    apply): ``run.mcap``, ``kpis.json``, ``timing.json`` are written; the outcome (record, KPIs,
    expectations) is returned. A mapping is validated as a file would be, its relative paths
    taken from the current folder.
    """
    from cosim.run.runner import run_scenario
    from cosim.scenario.load import parse_scenario

    if isinstance(scenario, Mapping):
        import yaml

        name = str(scenario.get("name", "scenario"))
        text = yaml.safe_dump(dict(scenario), sort_keys=False)
        return run_scenario(parse_scenario(text, Path.cwd() / f"{name}.yaml"), out_dir, **options)
    return run_scenario(scenario, out_dir, **options)
