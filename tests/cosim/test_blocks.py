"""Tests of cosim.blocks: port declarations and the Python block interface."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import errors
from cosim.blocks import FunctionBlock, PythonBlock, expand_ports, split_index


@pytest.mark.parametrize(
    "spec, names",
    [
        ({"q": 3}, ["q[1]", "q[2]", "q[3]"]),
        ({"F_x": 1, "v": 2}, ["F_x", "v[1]", "v[2]"]),
        (["a", "b[2]"], ["a", "b[2]"]),
    ],
)
def test_expand_ports(spec, names):
    assert expand_ports(spec) == names


@pytest.mark.parametrize(
    "name, parts", [("q[12]", ("q", 12)), ("E_total", ("E_total", None)), ("a[b]", ("a[b]", None))]
)
def test_split_index(name, parts):
    assert split_index(name) == parts


def test_zero_size_port_is_refused():
    with pytest.raises(errors.WiringError, match="size must be >= 1"):
        expand_ports({"q": 0})


@pytest.mark.parametrize("step", [0.0, -1.0, float("nan")])
def test_bad_step(step):
    with pytest.raises(errors.WiringError, match="step size"):
        FunctionBlock("b", step, {}, {"y": 1}, lambda t, u: {})


def test_python_block_sees_array_views_and_scalar_floats():
    seen = {}

    class B(PythonBlock):
        input_ports = {"q": 2, "s": 1}
        output_ports = {"y": 2}

        def step(self, t, inputs):
            seen.update(inputs)
            return {"y": inputs["q"] * inputs["s"]}

    b = B("b", 0.01, start={"q": [1.0, 2.0], "s": 3.0})
    assert b.start_values() == {"q[1]": 1.0, "q[2]": 2.0, "s": 3.0}
    u, y = np.array([1.0, 2.0, 3.0]), np.zeros(2)
    b.bind(u, y)
    b.exchange(0.0)
    assert isinstance(seen["s"], float) and seen["q"].shape == (2,)
    np.testing.assert_array_equal(y, [3.0, 6.0])


def test_unknown_output_key_is_a_step_error():
    b = FunctionBlock("b", 0.01, {}, {"y": 1}, lambda t, u: {"z": 1.0})
    b.bind(np.zeros(0), np.zeros(1))
    with pytest.raises(errors.StepError, match="unknown output 'z'"):
        b.exchange(0.0)


@pytest.mark.parametrize("value", [2.5, np.float64(2.5), [2.5], np.array([2.5]), 5 // 2 + 0.5, np.float32(2.5)])
def test_a_scalar_output_takes_a_float_or_a_one_element_sequence(value):
    b = FunctionBlock(
        "b", 0.01, {}, {"a": 1, "w": 2}, lambda t, u: {"a": value, "w": [1.0, value if np.ndim(value) == 0 else 2.5]}
    )
    y = np.zeros(3)
    b.bind(np.zeros(0), y)
    b.exchange(0.0)
    assert y.tolist() == [2.5, 1.0, 2.5]
