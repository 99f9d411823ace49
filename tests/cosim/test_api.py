"""The front door: root exports, wiring by name, one-call simulation, the README's example."""

from __future__ import annotations

import doctest
from pathlib import Path

import pytest

import cosim
from cosim import FunctionBlock, errors, interconnect, simulate

ROOT = Path(__file__).resolve().parents[2]


def _src(name, port="u", size=1, value=1.0):
    return FunctionBlock(name, 0.1, {}, {port: size}, lambda t, u: {port: [value] * size})


def _sink(name, port="u", size=1):
    return FunctionBlock(name, 0.1, {port: size}, {"y": size}, lambda t, u: {"y": u[port]})


def test_every_root_name_resolves_to_its_module():
    import importlib
    from types import ModuleType

    for name in cosim.__all__:
        obj = getattr(cosim, name)
        assert not isinstance(obj, ModuleType) and obj.__module__.startswith("cosim."), name
        importlib.import_module(f"cosim.{cosim._EXPORTS[name]}")  # a submodule import shadows nothing
        assert getattr(cosim, name) is obj, name
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        cosim.nope  # noqa: B018


def test_a_name_two_blocks_output_is_ambiguous_until_connected_explicitly():
    blocks = [_src("a", value=1.0), _src("b", value=2.0), _sink("c")]
    with pytest.raises(errors.WiringError) as exc:
        interconnect(blocks)
    assert exc.value.problems == ["input 'c.u' matches the outputs of 'a', 'b': connect it explicitly"]
    r = simulate(
        interconnect([_src("a", value=1.0), _src("b", value=2.0), _sink("c")], connections=[("b.u", "c.u")]),
        duration=0.2,
    )
    assert r["c.y"].tolist() == [2.0, 2.0, 2.0]


def test_sizes_must_match_to_connect_by_name_and_unmatched_inputs_stay_open():
    s = interconnect([_src("a", size=2), _sink("c", size=3), _sink("d", port="w")])
    assert s.wires() == []
    assert [str(w) for w in interconnect([_src("a", size=3), _sink("c", size=3)]).wires()] == [
        "a.u[1] -> c.u[1]",
        "a.u[2] -> c.u[2]",
        "a.u[3] -> c.u[3]",
    ]


def test_simulate_applies_events_and_picks_the_smallest_step():
    slow = FunctionBlock("slow", 0.2, {"k": 1}, {"y": 1}, lambda t, u: {"y": u["k"]})
    fast = FunctionBlock("fast", 0.1, {}, {"t": 1}, lambda t, u: {"t": t})
    r = simulate([slow, fast], duration=0.4, events=[(0.2, "slow.k", 5.0)])
    assert r.time.round(12).tolist() == [0.0, 0.1, 0.2, 0.3, 0.4]
    assert r["slow.y"].tolist() == [0.0, 0.0, 5.0, 5.0, 5.0]  # held between its own steps


def test_the_readme_python_api_example_runs(fmus):
    result = doctest.testfile(str(ROOT / "cosim" / "README.md"), module_relative=False, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 10 and result.failed == 0
