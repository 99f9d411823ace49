"""Tests of cosim.scenario.registry: how controllers plug in by name."""

from __future__ import annotations

import pytest

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.scenario.registry import controller_names, make_controller, register_controller


def pd_factory(name, step, gains, nominal):
    """A module-level factory, reachable as 'tests.cosim.test_registry:pd_factory'."""
    kp = float(gains["kp"])
    return FunctionBlock(name, step, {"q": 7}, {"F_x": 1}, lambda t, u: {"F_x": -kp * u["q"][0]})


def test_registered_factory_gets_gains_and_step():
    register_controller("test-pd", pd_factory)
    b = make_controller("test-pd", step=0.002, gains={"kp": 3.0})
    assert b.name == "controller" and b.step_size == 0.002 and "test-pd" in controller_names()


def test_module_path_form():
    b = make_controller("tests.cosim.test_registry:pd_factory", step=0.001, gains={"kp": 1.0}, allow_code=True)
    assert b.outputs == ["F_x"]


@pytest.mark.parametrize(
    "name, gains, fragment",
    [
        ("nobody-xyz", {}, "unknown controller 'nobody-xyz'"),
        ("test-pd-2", {}, "KeyError"),
        ("test-not-a-block", {}, "not a Block"),
    ],
)
def test_refusals_are_scenario_errors(name, gains, fragment):
    register_controller("test-pd-2", pd_factory)
    register_controller("test-not-a-block", lambda n, s, g, m: object())
    with pytest.raises(errors.ScenarioError, match=fragment):
        make_controller(name, step=0.001, gains=gains)
