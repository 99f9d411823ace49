"""Tests of slungload.defaults: the default wiring by contract names, with stand-ins for later FMUs."""

from __future__ import annotations

import re

import pytest

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.system import System
from slungload.defaults import project_fmu, wire_default

MEAS = {"v_platform_body": 3, "euler_platform": 3, "imu_load_acc": 3, "imu_load_gyro": 3}


def _stand_ins(actuator=True, estimator=True, controller_inputs=None):
    def blk(name, ins, outs):
        return FunctionBlock(name, 0.001, ins, outs, lambda t, u: {}, direct_feedthrough=False)

    blocks = [
        blk("plant", {"F_x": 1, "F_y": 1, "tau_z": 1, "F_wind_platform": 3}, {"q": 7, "qd": 7, "p_platform": 3, **MEAS})
    ]
    if actuator:
        blocks.append(blk("actuator", {"u_cmd": 3, "motor_ok": 6}, {"u": 3, "F_motor": 6, "E_metric": 1}))
    if estimator:
        blocks.append(
            blk("estimator", {**MEAS, "F_x": 1, "F_y": 1, "tau_z": 1}, {"q_hat": 7, "qd_hat": 7, "L1_hat": 1})
        )
    blocks.append(
        FunctionBlock(
            "controller",
            0.002,
            controller_inputs or {"q": 7, "qd": 7},
            {"F_x": 1, "F_y": 1, "tau_z": 1},
            lambda t, u: {},
        )
    )
    return System(blocks)


def _pairs(system):
    return {(s, d) for s, d in system.connections}


def test_full_default_system_true_state():
    s = _stand_ins(controller_inputs={"q": 7, "qd": 7, "p_platform": 3, "L1_hat": 1})
    wire_default(s, "true_state")
    c = _pairs(s)
    assert ("controller.F_x", "actuator.u_cmd[1]") in c and ("actuator.u[3]", "plant.tau_z") in c
    assert ("actuator.u[1]", "estimator.F_x") in c and ("plant.imu_load_gyro", "estimator.imu_load_gyro") in c
    assert ("plant.q", "controller.q") in c and ("plant.p_platform", "controller.p_platform") in c
    assert ("estimator.L1_hat", "controller.L1_hat") in c
    assert sorted(s.order()) == ["actuator", "controller", "estimator", "plant"]  # no algebraic loop
    assert len(s.wires()) == 3 + 3 + 3 + 12 + 14 + 3 + 1


def test_estimator_feedback():
    s = _stand_ins()
    wire_default(s, "estimator")
    c = _pairs(s)
    assert ("estimator.q_hat", "controller.q") in c and ("estimator.qd_hat", "controller.qd") in c
    assert ("plant.q", "controller.q") not in c


def test_without_actuator_the_controller_drives_the_plant():
    s = _stand_ins(actuator=False, estimator=False)
    wire_default(s)
    assert {("controller.F_x", "plant.F_x"), ("controller.tau_z", "plant.tau_z")} <= _pairs(s)


def test_estimator_feedback_without_estimator():
    with pytest.raises(errors.ScenarioError, match="needs an estimator"):
        wire_default(_stand_ins(estimator=False), "estimator")


def test_project_fmu_picks_the_fmi_version(fmus, fmus3, build_dir):
    assert project_fmu("plant", build_dir) == project_fmu("plant@fmi2", build_dir) == fmus["plant"]
    assert project_fmu("actuator_omni8@fmi3", build_dir) == fmus3["actuator_omni8"]
    with pytest.raises(errors.FmuError, match="'plant@fmi4': after '@' one of fmi2, fmi3 expected"):
        project_fmu("plant@fmi4", build_dir)
    with pytest.raises(errors.FmuError, match="the project has no FMU 'crane'"):
        project_fmu("crane@fmi3", build_dir)


def test_unwritable_build_folder_is_an_fmu_error_naming_it(tmp_path, monkeypatch):
    """``$SLUNGLOAD_BUILD_DIR`` (or the per-user cache) that cannot take a build: the FMU is not
    there yet, so it must be built, and the failure is the documented FmuError (a CosimError,
    which the CLI reports as one line) naming the folder. A regular file stands for the read-only
    folder (the tests run as root, which ignores permission bits)."""
    blocked = tmp_path / "cache"
    blocked.write_text("not a folder")
    monkeypatch.setenv("SLUNGLOAD_BUILD_DIR", str(blocked))
    with pytest.raises(errors.FmuError, match=re.escape(f"the build folder {blocked / 'fmus'} is not writable")):
        project_fmu("plant")


def test_our_application_declares_its_words():
    """slungload's default system names the feedbacks its wiring knows and the disturbance labels."""
    from cosim.scenario.schema import OPEN_KEYS, _key_schema, scenario_schema

    schema = scenario_schema()
    assert _key_schema(schema, OPEN_KEYS["system.feedback"])["enum"] == ["true_state", "estimator"]
    assert _key_schema(schema, OPEN_KEYS["disturbances.kind"])["enum"] == ["wind", "signal"]
