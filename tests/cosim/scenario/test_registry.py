"""Tests of cosim.scenario.registry: how controllers plug in by name, and that no test leaves a name behind."""

from __future__ import annotations

import pytest

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.observe.kpi import kpi_names, register_kpis
from cosim.scenario.registry import controller_names, make_controller, register_controller
from cosim.scenario.signals import Gain, block_types, make_block, register_block_type
from tests.conftest import registries_restored


def pd_factory(name, step, gains, nominal):
    """A module-level factory, reachable as 'tests.cosim.scenario.test_registry:pd_factory'."""
    kp = float(gains["kp"])
    return FunctionBlock(name, step, {"q": 7}, {"F_x": 1}, lambda t, u: {"F_x": -kp * u["q"][0]})


def test_registered_factory_gets_gains_and_step():
    register_controller("test-pd", pd_factory)
    b = make_controller("test-pd", step=0.002, gains={"kp": 3.0})
    assert b.name == "controller" and b.step_size == 0.002 and "test-pd" in controller_names()


def test_module_path_form():
    b = make_controller("tests.cosim.scenario.test_registry:pd_factory", step=0.001, gains={"kp": 1.0}, allow_code=True)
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


def test_the_registries_are_restored_after_a_test():
    """What the autouse fixture of tests/conftest.py does around every test: new names are gone,
    a replaced built-in is back, and what was there before stays."""
    before = (controller_names(), kpi_names(), block_types())
    builtin = "gain"
    with registries_restored():
        register_controller("test-leak", pd_factory)
        register_kpis("test-leak", lambda result: {})
        register_block_type("test-leak", lambda name, step, options: pd_factory(name, step, {"kp": 1}, {}))
        register_block_type(builtin, lambda name, step, options: pd_factory(name, step, {"kp": 1}, {}))
        assert all("test-leak" in names for names in (controller_names(), kpi_names(), block_types()))
    assert (controller_names(), kpi_names(), block_types()) == before
    assert isinstance(make_block(builtin, "g", 0.01, {"gain": 2.0}), Gain)
