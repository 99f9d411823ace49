"""Tests of cosim.system: connections by port name, signal-flow order, algebraic loops."""

from __future__ import annotations

import pytest

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.system import System


def _blk(name, ins, outs, ft=True):
    return FunctionBlock(name, 0.01, ins, outs, lambda t, u: {}, direct_feedthrough=ft)


@pytest.mark.parametrize(
    "src, dst, expected",
    [
        ("a.q", "b.q", ["a.q[1] -> b.q[1]", "a.q[2] -> b.q[2]", "a.q[3] -> b.q[3]"]),
        ("a.q[2]", "b.s", ["a.q[2] -> b.s"]),
        ("a.f", "b.q[3]", ["a.f -> b.q[3]"]),
    ],
)
def test_whole_and_element_ports(src, dst, expected):
    s = System([_blk("a", {}, {"q": 3, "f": 1}), _blk("b", {"q": 3, "s": 1}, {})])
    s.connect(src, dst)
    assert [str(w) for w in s.wires()] == expected


def test_every_problem_is_listed():
    s = System([_blk("a", {"i": 1}, {"q": 3}), _blk("b", {"q": 2, "s": 1}, {"o": 1})])
    s.connect("a.q", "b.q")  # size mismatch
    s.connect("a.nope", "b.s")  # unknown port
    s.connect("c.x", "b.s")  # unknown block
    s.connect("b.o", "a.q[1]")  # q is an output of a
    s.connect("a.q[1]", "b.s")
    s.connect("a.q[2]", "b.s")  # driven twice
    with pytest.raises(errors.WiringError) as info:
        s.wires()
    p = info.value.problems
    assert len(p) == 5, p
    assert any("sizes differ (3 outputs, 2 inputs)" in x for x in p)
    assert any("no output 'nope'" in x and "outputs: q" in x for x in p)
    assert any("no block 'c'" in x for x in p)
    assert any("has no input 'q[1]' ('q[1]' is an output)" in x for x in p)
    assert any("'b.s' is driven twice: by a.q[1] and by a.q[2]" in x for x in p)


def test_order_follows_feedthrough_edges_not_insertion():
    s = System([_blk("ctrl", {"m": 1}, {"u": 1}), _blk("sensor", {"x": 1}, {"m": 1}), _blk("src", {}, {"x": 1})])
    s.connect("src.x", "sensor.x")
    s.connect("sensor.m", "ctrl.m")
    assert s.order() == ["src", "sensor", "ctrl"]


def test_algebraic_loop_names_its_ports():
    s = System([_blk("a", {"i": 1}, {"o": 1}), _blk("b", {"i": 1}, {"o": 1})])
    s.connect("a.o", "b.i")
    s.connect("b.o", "a.i")
    with pytest.raises(errors.AlgebraicLoopError) as info:
        s.order()
    msg = str(info.value)
    assert "algebraic loop" in msg
    for port in ("a.o", "b.i", "b.o", "a.i"):
        assert port in msg


def test_loop_through_a_non_feedthrough_block_is_fine():
    s = System([_blk("a", {"i": 1}, {"o": 1}), _blk("delay", {"i": 1}, {"o": 1}, ft=False)])
    s.connect("a.o", "delay.i")
    s.connect("delay.o", "a.i")
    assert sorted(s.order()) == ["a", "delay"]


def test_remove_and_replace_keep_wiring_consistent():
    s = System([_blk("a", {}, {"o": 1}), _blk("b", {"i": 1}, {})], [("a.o", "b.i")])
    s.replace(_blk("a", {}, {"o": 1}))
    assert len(s.wires()) == 1
    s.remove("a")
    assert s.connections == [] and list(s.blocks) == ["b"]
    with pytest.raises(errors.WiringError, match="no block 'zz'"):
        s.remove("zz")


@pytest.mark.parametrize("ref", ["plant", ".q", "plant.", ""])
def test_bad_port_reference(ref):
    with pytest.raises(errors.WiringError, match="block.port"):
        System().connect(ref, "a.b")
