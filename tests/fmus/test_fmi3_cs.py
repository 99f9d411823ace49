"""The FMI 3.0 builds (fmus/common/fmi3_cs.c): conformance, the standard's state machine, and
bit-for-bit agreement with the FMI 2.0 builds in fmpy and in our master."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from cosim.scenario.assemble import assemble
from cosim.scenario.load import parse_scenario
from fmus.build import FMUS

NAMES = [s.name for s in FMUS]
CONTRACTS = {s.name: s.contract() for s in FMUS}
H = 1e-3
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


@pytest.mark.parametrize("name", NAMES)
def test_validate_fmu_is_clean(name, fmus3):
    assert validate_fmu(str(fmus3[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_same_table_as_the_fmi2_build(name, fmus, fmus3):
    """Same names, value references, causalities, starts, units and ranges; plus ``time``."""
    md2, md3 = read_model_description(str(fmus[name])), read_model_description(str(fmus3[name]))
    assert md3.fmiVersion == "3.0" and md3.guid == md2.guid == CONTRACTS[name].token()
    assert md3.coSimulation.modelIdentifier == md2.coSimulation.modelIdentifier
    assert md3.coSimulation.hasEventMode is False

    def row(v):
        return (v.valueReference, v.causality, v.variability, v.initial, v.start, v.unit, v.min, v.max, v.description)

    v2 = {v.name: v for v in md2.modelVariables}
    v3 = {v.name: v for v in md3.modelVariables}
    time = v3.pop("time")
    assert (time.causality, time.type, time.unit) == ("independent", "Float64", "s")
    assert time.valueReference == len(v2) == CONTRACTS[name].time_value_reference()
    assert list(v3) == list(v2)
    for n, v in v2.items():
        assert (v3[n].type, row(v3[n])) == (FMI3_TYPE[v.type], row(v)), n
    assert [u.variable.name for u in md3.outputs] == [u.variable.name for u in md2.outputs]
    # no feedthrough but where the contract says so (the controller's outputs), as in FMI 2.0
    assert [[d.name for d in u.dependencies] for u in md3.outputs] == [
        [d.name for d in u.dependencies] for u in md2.outputs
    ]
    assert all(u.dependencies == [] for u in md3.outputs) == (not CONTRACTS[name].feedthrough)
    assert [u.variable.name for u in md3.initialUnknowns] == [u.variable.name for u in md2.initialUnknowns]


def _signal(t, k):
    return 0.5 * np.sin(2.0 * np.pi * (k + 1) * 0.7 * t) + 0.1 * k


#: what each FMU is driven with in fmpy: start values and real inputs (a function of time)
DRIVE = {
    "plant": (
        {"q_start[1]": 0.2, "q_start[6]": -0.1, "n_substeps": 2},
        {"F_x": 0, "F_y": 1, "tau_z": 2, "F_wind_load[1]": 3},
    ),
    "actuator_planar6": ({"tau_motor": 0.02}, {"u_cmd[1]": 0, "u_cmd[2]": 1, "u_cmd[3]": 2}),
    "actuator_omni8": ({"mode": 1}, {"u_cmd[1]": 0, "u_cmd[2]": 1, "u_cmd[3]": 2}),
    "estimator": (
        {"load_estimator": 1, "seed": 7},
        {"euler_platform[1]": 0, "imu_load_gyro[2]": 1, "F_x": 2, "v_platform_body[1]": 3},
    ),
    "controller": (
        {"integral": True, "K_is[1,1]": 100.0, "K_is[2,2]": 100.0, "K_is[3,3]": 10.0},
        {"q[1]": 0, "q[2]": 1, "q[6]": 2, "qd[1]": 3, "u[1]": 4, "saturated": 5},
    ),
    "crane_boom": ({"F_static[3]": -60.0, "n_substeps": 2}, {"p.e[1]": 0, "p.e[3]": 1, "slew_rate": 2}),
}


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_simulation_equals_the_fmi2_build_bit_for_bit(name, fmus, fmus3):
    start, inputs = DRIVE[name]
    t = np.arange(1001) * H
    signals = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in inputs])
    signals["time"] = t
    for n, k in inputs.items():
        signals[n] = _signal(t, k)
    runs = [
        simulate_fmu(str(path), stop_time=1.0, step_size=H, output_interval=H, start_values=start, input=signals)
        for path in (fmus[name], fmus3[name])
    ]
    assert runs[0].dtype.names == runs[1].dtype.names and len(runs[0]) == len(t)
    moving = [n for n in runs[0].dtype.names if np.ptp(runs[0][n].astype(float)) > 0]
    assert len(moving) > 3, "the drive must move the outputs"
    diff = {n: float(np.max(np.abs(runs[0][n].astype(float) - runs[1][n].astype(float)))) for n in runs[0].dtype.names}
    assert max(diff.values()) == 0.0, {n: d for n, d in diff.items() if d}


_SCENARIO = """name: fmi{fmi}
simulation: {{duration: 2.0, step: 0.001}}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {{name: composite, step: 0.001, gains: {{preset: sim-fl}}}}
logging: {{rate: 1000}}
{extra}system:
  feedback: {feedback}
  blocks:
    plant: {{fmu: "project:plant{at}"}}
    actuator: {{fmu: "project:{actuator}{at}"}}
    estimator: {{fmu: "project:estimator{at}"}}
"""


@pytest.mark.parametrize(
    "actuator, feedback",
    [("actuator_planar6", "true_state"), ("actuator_omni8", "true_state"), ("actuator_planar6", "estimator")],
)
def test_default_system_in_our_master_equals_the_fmi2_build_bit_for_bit(actuator, feedback, fmus, fmus3, tmp_path):
    """The default system, 2 s, every signal logged at every step (the estimator's full EKF
    in the loop with ``feedback: estimator``)."""
    extra = "parameters: {estimator.load_estimator: 1}\n" if feedback == "estimator" else ""
    results = []
    for fmi, at in ((2, ""), (3, "@fmi3")):
        path = tmp_path / f"fmi{fmi}.yaml"
        path.write_text(_SCENARIO.format(fmi=fmi, at=at, actuator=actuator, feedback=feedback, extra=extra))
        asm = assemble(parse_scenario(path.read_text(), path))
        versions = {b.info.fmi_version for b in asm.system.blocks.values() if getattr(b, "is_fmu", False)}
        assert versions == {f"{fmi}.0"}
        result = asm.master.run(n_steps=asm.n_steps)
        assert result.status == "ok", result.error
        results.append(result)
    a, b = results
    assert a.names == b.names and a.values.shape == b.values.shape == (2001, len(a.names))
    assert np.ptp(a["plant.q[1]"]) > 0.05 and np.ptp(a["estimator.L1_hat"]) > 0
    assert np.array_equal(a.values, b.values), float(np.max(np.abs(a.values - b.values)))


# ------------------------------------------------------------------ the state machine
class Instance:
    """One FMI 3.0 Co-Simulation instance through fmpy, with its log messages."""

    def __init__(self, path, logging=True, event_mode=False):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []
        self.fmu = FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=extract(str(path)),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="t3",
        )

        def log(env, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.fmu.instantiate(loggingOn=logging, eventModeUsed=event_mode, logMessage=log)

    def initialize(self, start=None, stop=None):
        self.fmu.enterInitializationMode(startTime=0.0, stopTime=stop)
        for n, v in (start or {}).items():
            self.fmu.setFloat64([self.vr[n]], [v])
        self.fmu.exitInitializationMode()

    def get(self, *names):
        return np.array(self.fmu.getFloat64([self.vr[n] for n in names]))

    def step(self, n, t0=0.0):
        for k in range(n):
            flags = self.fmu.doStep(t0 + k * H, H)
        return flags

    def fails(self, call, message):
        """``call`` returns fmi3Error and logs ``message``; the instance is then Terminated."""
        with pytest.raises(FMICallException) as info:
            call()
        assert info.value.status == 3
        errors = [m for s, _, m in self.messages if s == 3]
        assert errors and message in errors[-1], errors
        with pytest.raises(FMICallException):
            self.fmu.doStep(0.0, H)
        assert "in state Terminated (after an error)" in self.messages[-1][2]

    def close(self):
        self.fmu.freeInstance()


@pytest.fixture
def plant3(fmus3):
    inst = Instance(fmus3["plant"])
    yield inst
    inst.close()


def test_enter_step_mode_after_initialization_is_illegal(plant3):
    """exitInitializationMode goes to Step Mode (eventModeUsed = false); enterStepMode is
    legal only in Event Mode: a master that calls it fails here."""
    plant3.initialize()
    plant3.fails(plant3.fmu.enterStepMode, "fmi3EnterStepMode must not be called in state Step Mode")
    plant3.fmu.reset()  # back to Instantiated: usable again
    plant3.initialize()
    assert plant3.step(1)[3] == H


def test_event_mode_is_refused_at_instantiation(fmus3):
    messages = []
    md = read_model_description(str(fmus3["plant"]))
    fmu = FMU3Slave(
        guid=md.guid, unzipDirectory=extract(str(fmus3["plant"])), modelIdentifier="plant", instanceName="ev"
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(eventModeUsed=True, logMessage=lambda e, s, c, m: messages.append(m.decode()))
    assert messages == ["fmi3InstantiateCoSimulation: eventModeUsed = true, but this FMU has hasEventMode = false"]


def test_do_step_flags_and_time(plant3):
    plant3.initialize(start={"q_start[1]": 0.1})
    for k in range(5):
        event, terminate, early, last = plant3.fmu.doStep(k * H, H)
        assert (event, terminate, early) == (False, False, False)
        assert last == 0.0 + (k + 1) * H  # t = t0 + n h, not accumulated
    assert plant3.get("time")[0] == 5 * H


@pytest.mark.parametrize(
    "stage, call, message",
    [
        ("instantiated", lambda f: f.doStep(0.0, H), "fmi3DoStep must not be called in state Instantiated"),
        (
            "instantiated",
            lambda f: f.exitInitializationMode(),
            "fmi3ExitInitializationMode must not be called in state Instantiated",
        ),
        ("instantiated", lambda f: f.terminate(), "fmi3Terminate must not be called in state Instantiated"),
        ("init", lambda f: f.doStep(0.0, H), "fmi3DoStep must not be called in state Initialization Mode"),
        ("init", lambda f: f.enterStepMode(), "fmi3EnterStepMode must not be called in state Initialization Mode"),
        (
            "step",
            lambda f: f.enterInitializationMode(),
            "fmi3EnterInitializationMode must not be called in state Step Mode",
        ),
        ("step", lambda f: f.enterEventMode(), "eventModeUsed = false"),
        ("step", lambda f: f.updateDiscreteStates(), "fmi3UpdateDiscreteStates must not be called in state Step Mode"),
        (
            "step",
            lambda f: f.doStep(0.5, H),
            "expected communication point 0.0000000000000000 but was 0.5000000000000000",
        ),
        ("step", lambda f: f.doStep(0.0, 0.0), "communication step size must be > 0 but was 0"),
        ("step", lambda f: f.fmi3EnterContinuousTimeMode(f.component), "Model Exchange only"),
        ("terminated", lambda f: f.setFloat64([0], [1.0]), "fmi3SetFloat64 must not be called in state Terminated"),
        ("terminated", lambda f: f.terminate(), "fmi3Terminate must not be called in state Terminated"),
    ],
)
def test_call_order(plant3, stage, call, message):
    if stage != "instantiated":
        plant3.fmu.enterInitializationMode(startTime=0.0)
    if stage in ("step", "terminated"):
        plant3.fmu.exitInitializationMode()
    if stage == "terminated":
        plant3.fmu.terminate()
    plant3.fails(lambda: call(plant3.fmu), message)


@pytest.mark.parametrize(
    "stage, call, message",
    [
        (
            "step",
            lambda i: i.fmu.setFloat64([i.vr["q_start[1]"]], [0.3]),
            "q_start[1] is a fixed parameter and cannot be set after initialization",
        ),
        ("step", lambda i: i.fmu.setFloat64([i.vr["F_x"]], [math.nan]), "F_x = nan is not a finite number"),
        ("step", lambda i: i.fmu.setFloat64([i.vr["q[1]"]], [0.0]), "q[1] is an output"),
        ("step", lambda i: i.fmu.setFloat64([i.vr["L1"]], [-1.0]), "L1 = -1 must be greater than 0"),
        ("init", lambda i: i.fmu.setFloat64([i.vr["m_hook"]], [-0.5]), "m_hook = -0.5 is outside [0, inf]"),
        ("init", lambda i: i.fmu.setInt32([i.vr["n_substeps"]], [0]), "n_substeps = 0 is outside [1, 100000]"),
        ("init", lambda i: i.fmu.setFloat64([i.vr["time"]], [1.0]), "time (vr 84) is the independent variable"),
        ("init", lambda i: i.fmu.getInt32([i.vr["L1"]]), "variable L1 (vr 0) is Float64, not Int32"),
        ("init", lambda i: i.fmu.getFloat64([i.vr["n_substeps"]]), "variable n_substeps (vr 34) is Int32, not Float64"),
        ("init", lambda i: i.fmu.getUInt64([0]), "variable L1 (vr 0) is Float64, not UInt64"),
        ("init", lambda i: i.fmu.getFloat64([1000]), "unknown value reference 1000 (the FMU has 0..84)"),
        ("init", lambda i: i.fmu.getFloat64([0], nValues=2), "2 values for 1 value references"),
        ("init", lambda i: i.fmu.setDebugLogging(True, ["logNothing"]), "unknown log category 'logNothing'"),
    ],
)
def test_bad_values_and_references_name_the_variable(plant3, stage, call, message):
    plant3.fmu.enterInitializationMode(startTime=0.0)
    if stage == "step":
        plant3.fmu.exitInitializationMode()
    plant3.fails(lambda: call(plant3), message)


def test_tunable_parameter_in_step_mode(plant3):
    plant3.initialize(start={"q_start[1]": 0.2})
    plant3.fmu.setFloat64([plant3.vr["L1"]], [0.8])
    assert plant3.get("L1")[0] == 0.8
    assert any("tunable parameter L1 changed at t = 0" in m for _, _, m in plant3.messages)


def test_stop_time_is_enforced(plant3):
    plant3.initialize(stop=2 * H)
    plant3.step(2)
    plant3.fails(
        lambda: plant3.fmu.doStep(2 * H, H), "the step to 0.0030000000000000 would pass stopTime = 0.0020000000000000"
    )


def test_fmu_state_restores_and_serializes(plant3, fmus3):
    plant3.initialize(start={"q_start[1]": 0.2, "q_start[6]": -0.1})
    plant3.step(10)
    state = plant3.fmu.getFMUState()
    plant3.step(10, t0=10 * H)
    first = plant3.get("q[1]", "q[6]", "qd[7]", "time")
    plant3.fmu.setFMUState(state)
    plant3.step(10, t0=10 * H)
    assert np.array_equal(plant3.get("q[1]", "q[6]", "qd[7]", "time"), first)
    blob = plant3.fmu.serializeFMUState(state)
    other = Instance(fmus3["plant"])
    try:
        restored = other.fmu.deserializeFMUState(blob)
        other.fmu.setFMUState(restored)  # from Instantiated straight into Step Mode
        other.step(10, t0=10 * H)
        assert np.array_equal(other.get("q[1]", "q[6]", "qd[7]", "time"), first)
        other.fmu.freeFMUState(restored)
    finally:
        other.close()
    plant3.fmu.freeFMUState(state)
    actuator = Instance(fmus3["actuator_planar6"])
    try:
        actuator.fails(lambda: actuator.fmu.deserializeFMUState(blob), "fmi3DeserializeFMUState: expected")
    finally:
        actuator.close()


def test_int32_and_boolean_variables(fmus3):
    act = Instance(fmus3["actuator_planar6"])
    try:
        act.fmu.enterInitializationMode(startTime=0.0)
        act.fmu.setBoolean([act.vr["motor_ok[1]"], act.vr["motor_ok[2]"]], [False, False])
        act.fmu.exitInitializationMode()
        assert act.fmu.getInt32([act.vr["mode"]]) == [0]
        act.fmu.setFloat64([act.vr[f"u_cmd[{j}]"] for j in (1, 2, 3)], [5.0, 0.0, 0.0])
        act.step(1)
        assert act.fmu.getBoolean([act.vr["span_lost"], act.vr["motor_ok[3]"]]) == [True, True]
        act.fmu.setInt32([act.vr["mode"]], [1])  # tunable
        assert act.fmu.getInt32([act.vr["mode"]]) == [1]
        act.fails(lambda: act.fmu.setInt32([act.vr["mode"]], [2]), "mode = 2 is outside [0, 1]")
    finally:
        act.close()


def test_logging_off_still_reports_errors(fmus3):
    quiet = Instance(fmus3["plant"], logging=False)
    try:
        quiet.initialize()
        quiet.step(3)
        assert quiet.messages == []
        quiet.fails(quiet.fmu.enterStepMode, "fmi3EnterStepMode must not be called in state Step Mode")
    finally:
        quiet.close()


def test_after_an_error_set_fmu_state_continues(plant3):
    """The standard: after fmi3Error the instance is Terminated; a saved state restores it."""
    plant3.initialize(start={"q_start[2]": 0.1})
    plant3.step(3)
    state = plant3.fmu.getFMUState()
    expected = plant3.step(4, t0=3 * H)[3], plant3.get("q[2]", "qd[2]")
    plant3.fmu.setFMUState(state)
    plant3.fails(lambda: plant3.fmu.doStep(1.0, H), "expected communication point 0.0030000000000000")
    plant3.fmu.setFMUState(state)
    last = plant3.step(4, t0=3 * H)[3]
    assert (last, *plant3.get("q[2]", "qd[2]")) == (expected[0], *expected[1])
    plant3.fmu.freeFMUState(state)
