"""Model Exchange FMUs as blocks: agreement with fmpy.simulate_fmu, events, termination, strictness, closed loop."""

from __future__ import annotations

import ctypes
from pathlib import Path

import fmpy
import numpy as np
import pytest

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.fmu_block import FmuBlock
from cosim.fmu_me import solver_options
from cosim.master import Master
from cosim.system import System
from tests.cosim.me_fmus import compile_me, pack_me_fmu

H = 0.01  # communication step = fmpy's output interval
RTOL = 1e-5  # fmpy's default relative tolerance, ours too
# Agreement bound: 10 * rtol * (the output's scale, 1 for these models). Measured (both FMI
# versions, same max_step as fmpy): BouncingBall h 1.4e-14, v 4.9e-13 (bounce times 4.1e-14 s
# apart); Dahlquist x 3.7e-15; VanDerPol x0 4.8e-15, x1 8.4e-15; Stair 0; Feedthrough y 4.4e-16,
# x 1.1e-16; bounce / reset / crossing counts equal.
BOUND = 10 * RTOL

# model, stop time, parameters (start values), input held
CASES = {
    "BouncingBall": (3.0, {}, None),
    "Dahlquist": (10.0, {"x_reset": 0.3}, None),
    "VanDerPol": (10.0, {}, None),
    "Stair": (12.0, {}, None),
    "Feedthrough": (10.0, {}, 1.0),
}


@pytest.fixture(scope="session")
def me_libs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The strict ME test models compiled once per FMI version."""
    d = tmp_path_factory.mktemp("melib")
    return {v: compile_me(v, d / f"me{v[0]}.so") for v in ("2.0", "3.0")}


@pytest.fixture
def me_fmu(me_libs: dict[str, Path], tmp_path: Path):
    def make(model: str, version: str = "2.0", experiment: str = "") -> Path:
        return pack_me_fmu(model, version, me_libs[version], tmp_path / f"{model}{version[0]}.fmu", experiment)

    return make


def _run_block(block: FmuBlock, stop: float, u: float | None) -> tuple[np.ndarray, np.ndarray, str]:
    """Step one block alone as the master would; ``(times, outputs, status)``."""
    block.select_inputs({"u"} if u is not None else set())
    block.setup(0.0)
    if u is not None:
        block.u[:] = u
    ts, ys, status = [], [], "ok"
    try:
        n = round(stop / H)
        for k in range(n + 1):
            t = k * H
            block.read_state_outputs(t)
            block.exchange(t)
            ts.append(t)
            ys.append(block.y.copy())
            if k < n:
                block.advance(t, H)
    except errors.TerminationRequested as exc:
        status = f"terminated at {exc.time}"
        t = ts[-1] + H
        block.read_state_outputs(t)
        ts.append(t)
        ys.append(block.y.copy())
    return np.array(ts), np.array(ys), status


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("model", list(CASES))
def test_agrees_with_fmpy(me_fmu, model: str, version: str) -> None:
    stop, params, u = CASES[model]
    path = me_fmu(model, version)
    block = FmuBlock("m", path, H, parameters=params, solver={"max_step": stop / 50})
    try:
        t, y, status = _run_block(block, stop, u)
        events = block.events
    finally:
        block.close()
    start = dict(params, **({"u": u} if u is not None else {}))
    ref = fmpy.simulate_fmu(str(path), stop_time=stop, output_interval=H, relative_tolerance=RTOL,
                            start_values=start, record_events=False)
    # at a termination fmpy stops before recording the time reached; we record it (one row more)
    n = len(ref)
    assert len(t) == n + (model == "Stair")
    np.testing.assert_allclose(ref["time"], t[:n], rtol=0, atol=1e-12)
    for i, name in enumerate(block.outputs):
        diff = np.max(np.abs(y[:n, i] - ref[name]))
        assert diff <= BOUND, f"{model} FMI {version} {name}: max |ours - fmpy| = {diff:.3g} > {BOUND}"
    if model == "BouncingBall":
        bounces = y[:n, block.outputs.index("bounces")]
        assert events["state"] == bounces[-1] > 3
        # the bounce times (first grid point after each) are the same as fmpy's
        np.testing.assert_array_equal(np.flatnonzero(np.diff(bounces)), np.flatnonzero(np.diff(ref["bounces"])))
    if model == "Dahlquist":
        assert events["step"] == y[-1, block.outputs.index("resets")] > 0
    if model == "Stair":
        assert status == "terminated at 9.0" and t[-1] == pytest.approx(9.0)
        assert events["time"] == 9 and y[-1, 0] == 10
    if model == "Feedthrough":
        assert events["state"] == 1 and y[-1, block.outputs.index("crossings")] == 1


def test_bounce_times_located_to_tolerance(me_fmu) -> None:
    """The first impact of h = 1 - g t^2 / 2 is at sqrt(2 / 9.81) s; the located root is within rtol * 1 s."""
    block = FmuBlock("ball", me_fmu("BouncingBall"), 0.5)
    block.select_inputs(set())
    block.setup(0.0)
    try:
        block.advance(0.0, 0.5)  # the impact at 0.4515 s happens inside this step
        assert block.events["state"] == 1
        block.read_state_outputs(0.5)
        # after the bounce v = e g t_hit - g (0.5 - t_hit) with e = 0.7: the bounce time from v
        v = float(block.y[block.outputs.index("v")])
        t_hit = (v + 9.81 * 0.5) / (9.81 * 1.7)
        assert abs(t_hit - np.sqrt(2 / 9.81)) < RTOL  # measured 1.6e-6 s
    finally:
        block.close()


def test_feedthrough_declared_from_model_structure(me_fmu) -> None:
    block = FmuBlock("ft", me_fmu("Feedthrough"), H)
    try:
        assert block.feedthrough["y"] == frozenset({"u"})
        assert block.feedthrough["x"] == frozenset() and block.feedthrough["crossings"] == frozenset()
        assert block.needs_exchange()
    finally:
        block.close()


def test_input_jump_that_crosses_is_an_event(me_fmu) -> None:
    """x' = u - x: u jumps from 0 to 2 at t = 0.5; x crosses level 0.5 at 0.5 + ln(4/3) s."""
    block = FmuBlock("ft", me_fmu("Feedthrough", "3.0"), 0.05)
    block.select_inputs({"u"})
    block.setup(0.0)
    try:
        for k in range(40):
            t = k * 0.05
            block.u[:] = 0.0 if t < 0.5 - 1e-12 else 2.0
            block.read_state_outputs(t)
            block.exchange(t)
            if t > 0.5 - 1e-12:
                # y = k u + x follows the input at once (direct feedthrough, k = 2)
                assert float(block.y[block.outputs.index("y")]) == pytest.approx(
                    4.0 + float(block.y[block.outputs.index("x")]), abs=1e-12)
            block.advance(t, 0.05)
        block.read_state_outputs(2.0)
        x = float(block.y[block.outputs.index("x")])
        assert x == pytest.approx(2.0 - 2.0 * np.exp(-1.5), rel=1e-4)
        assert block.y[block.outputs.index("crossings")] == 1 and block.events["state"] == 1
    finally:
        block.close()


def test_tunable_parameter_set_in_event_mode(me_fmu) -> None:
    """The strict FMU refuses a tunable parameter in Continuous-Time Mode; the block sets it in Event Mode."""
    block = FmuBlock("ft", me_fmu("Feedthrough"), H)
    block.select_inputs({"u"})
    block.setup(0.0)
    try:
        block.u[:] = 1.0
        block.exchange(0.0)
        assert float(block.y[block.outputs.index("y")]) == pytest.approx(2.0)
        block.set_parameter("k", 5.0)
        block.exchange(0.0)
        assert float(block.y[block.outputs.index("y")]) == pytest.approx(5.0)
        block.advance(0.0, H)
        with pytest.raises(errors.ConnectionError, match="'level' is fixed"):
            block.set_parameter("level", 1.0)
    finally:
        block.close()


def test_strict_fmu_refuses_illegal_calls(me_fmu, tmp_path: Path) -> None:
    """The test FMU is strict: a call outside its states is an error naming "Illegal call sequence"."""
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    for version, cls in (("2.0", FMU2Model), ("3.0", FMU3Model)):
        path = me_fmu("BouncingBall", version)
        d = fmpy.extract(str(path), unzipdir=str(tmp_path / version))
        md = fmpy.read_model_description(str(path))
        messages: list[str] = []
        fmu = cls(guid=md.guid, unzipDirectory=d, modelIdentifier=md.modelExchange.modelIdentifier, instanceName="s")
        if version == "2.0":
            fmu.instantiate()
            status = fmu.dll.fmi2EnterContinuousTimeMode(fmu.component)
        else:
            fmu.instantiate(logMessage=lambda env, st, cat, msg, into=messages: into.append(msg.decode()))
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            # Event Mode after initialization: entering Event Mode again is illegal in FMI 3.0
            status = fmu.dll.fmi3EnterEventMode(fmu.component)
            assert any("Illegal call sequence" in m for m in messages)
        assert status == 3
        fmu.freeInstance()


def test_event_iteration_must_finish(me_fmu, tmp_path: Path) -> None:
    """Leaving Event Mode while newDiscreteStatesNeeded is true is refused by the strict FMU."""
    from fmpy.fmi2 import FMU2Model, fmi2EventInfo

    path = me_fmu("Stair")
    md = fmpy.read_model_description(str(path))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=fmpy.extract(str(path), unzipdir=str(tmp_path / "s")), modelIdentifier="me2",
                     instanceName="s")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    assert fmu.dll.fmi2EnterContinuousTimeMode(fmu.component) == 3  # no newDiscreteStates yet
    fmu.freeInstance()
    fmu = FMU2Model(guid=md.guid, unzipDirectory=fmpy.extract(str(path), unzipdir=str(tmp_path / "t")), modelIdentifier="me2",
                     instanceName="t")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    info = fmi2EventInfo()
    assert fmu.dll.fmi2NewDiscreteStates(fmu.component, ctypes.byref(info)) == 0
    assert not info.newDiscreteStatesNeeded and info.nextEventTimeDefined and info.nextEventTime == 1.0
    assert fmu.dll.fmi2EnterContinuousTimeMode(fmu.component) == 0
    fmu.freeInstance()


def test_closed_loop_with_a_co_simulation_fmu(me_fmu, tiny_fmu: Path) -> None:
    """An ME FMU in a loop with a CS FMU: the CS tiny integrates v = y (its own y = 2 v is not used);
    the ME Feedthrough gets u = x[1] of the tiny FMU. The loop runs through the master's exchange."""
    system = System()
    me = FmuBlock("plant", me_fmu("Feedthrough", "3.0"), H)
    cs = FmuBlock("ctrl", tiny_fmu, H)
    src = FunctionBlock("ref", H, {}, {"r": 1}, lambda t, u: {"r": np.array([1.0])})
    for b in (me, cs, src):
        system.add(b)
    system.connect("ref.r", "ctrl.u[1]")
    system.connect("ctrl.x[1]", "plant.u")
    system.connect("plant.y", "ctrl.v")
    result = Master(system, H).run(duration=2.0)
    assert result.status == "ok"
    # ctrl.x[1] integrates r = 1 (x[1] = t, held over each step); the ME plant's x' = u - x with
    # u = t (zero-order hold) is x = t - 1 + e^-t up to O(h); y = 2 u + x feeds through at once
    t = result.time
    u = result["ctrl.x[1]"]
    np.testing.assert_allclose(u, t, atol=1e-12)
    np.testing.assert_allclose(result["plant.y"], 2 * u + result["plant.x"], atol=1e-12)
    np.testing.assert_allclose(result["plant.x"], t - 1 + np.exp(-t), atol=H)
    np.testing.assert_allclose(result["ctrl.y"], 2 * result["plant.y"], atol=1e-12)


def test_block_choice_and_options(me_fmu, tiny_fmu: Path) -> None:
    me = me_fmu("VanDerPol")
    assert FmuBlock("a", me, H).interface == "model_exchange"
    assert FmuBlock("b", tiny_fmu, H).interface == "co_simulation"
    with pytest.raises(errors.FmuError, match="no Model Exchange interface"):
        FmuBlock("c", tiny_fmu, H, interface="model_exchange")
    with pytest.raises(errors.FmuError, match="'solver' applies to Model Exchange only"):
        FmuBlock("d", tiny_fmu, H, solver={"rtol": 1e-6})
    with pytest.raises(errors.ScenarioError) as exc:
        FmuBlock("e", me, H, solver={"method": "rk4", "rtol": -1, "step": 2})
    assert len(exc.value.problems) == 3
    # the FMU's DefaultExperiment tolerance is the default rtol
    de = me_fmu("Dahlquist", "3.0", '<DefaultExperiment tolerance="1e-7"/>')
    assert FmuBlock("f", de, H)._adapter_kwargs["solver"].rtol == 1e-7
    assert solver_options(None).rtol == 1e-5


@pytest.mark.parametrize("method", ["cvode_bdf", "cvode_adams"])
def test_tighter_tolerance_converges(me_fmu, method: str) -> None:
    """Dahlquist x = exp(-t): the error at rtol 1e-9 is below 1e-7, at 1e-5 it is above."""
    errs = {}
    for rtol in (1e-5, 1e-9):
        block = FmuBlock("d", me_fmu("Dahlquist"), 0.1, solver={"rtol": rtol, "method": method})
        t, y, _ = _run_block(block, 5.0, None)
        block.close()
        errs[rtol] = float(np.max(np.abs(y[:, 0] - np.exp(-t))))
    assert errs[1e-9] < 1e-7 < errs[1e-5]


def _trolley_scenario(folder: Path, fmu: Path, gain: float) -> Path:
    (folder / "Trolley.fmu").write_bytes(fmu.read_bytes())
    path = folder / "me_trolley.yaml"
    path.write_text(f"""name: me_trolley
description: "A vendor's ME-only trolley carries our plant's suspension point; anti-sway feedback"
simulation: {{duration: 10.0, step: 0.001}}
initial_state:
  q: [0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0]
system:
  remove: [estimator, actuator]
  blocks:
    trolley:
      fmu: Trolley.fmu
      step: 0.01
      solver: {{method: cvode_bdf, rtol: 1.0e-6}}
    sway: {{python: gain, step: 0.01, options: {{gain: {gain}}}}}
  connections:
    - {{from: 'plant.qd[2]', to: sway.u}}
    - {{from: sway.y, to: trolley.v_cmd}}
    - {{from: trolley.a, to: plant.a_suspension}}
controller: {{name: none}}
logging: {{rate: 100}}
""")
    return path


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_vendor_me_trolley_closes_an_anti_sway_loop(me_fmu, tmp_path: Path, plant_fmu: Path, version: str) -> None:
    """A scenario: an ME-only trolley FMU (v_cmd -> a, direct feedthrough) moves the plant's
    suspension point; the trolley's velocity command is -2 s * the swing rate qd[2]. Closed, the
    loop damps the 0.2 rad swing to below 0.02 rad within 8 s; open (gain 0) it keeps swinging."""
    from cosim.run import run_scenario

    fmu = me_fmu("Trolley", version)
    swing = {}
    for gain in (0.0, -2.0):
        folder = tmp_path / f"g{gain}"
        folder.mkdir()
        outcome = run_scenario(_trolley_scenario(folder, fmu, gain), folder / "out")
        r = outcome.result
        assert r.status == "ok"
        late = r.time > 8.0
        swing[gain] = float(np.max(np.abs(r["plant.q[2]"][late])))
        # a[1] = (v_cmd - v) / tau at the same communication point: the master's exchange phase
        # fed sway.y (computed from this step's plant.qd[2]) through the ME FMU at once
        np.testing.assert_allclose(r["trolley.a[1]"], (r["sway.y"] - r["trolley.v"]) / 0.5, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r["sway.y"], gain * r["plant.qd[2]"], rtol=0, atol=1e-15)
    assert swing[0.0] > 0.18 and swing[-2.0] < 0.02


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_termination_ends_the_run(me_fmu, version: str) -> None:
    """Stair sets terminateSimulation at its time event at 9 s: the run ends there, status terminated."""
    system = System()
    system.add(FmuBlock("stair", me_fmu("Stair", version), 0.5))
    result = Master(system, 0.5).run(duration=12.0)
    assert result.status == "terminated"
    assert result.terminated is not None and result.terminated["block"] == "stair"
    assert result.terminated["time"] == 9.0 and result.time[-1] == 9.0
    assert result["stair.counter"][-1] == 10 and result["stair.counter"][-2] == 9


def test_solver_failure_is_a_step_error(me_fmu) -> None:
    """Too few internal steps allowed for a stiff VanDerPol (mu = 1000) step: a StepError naming the option."""
    block = FmuBlock("vdp", me_fmu("VanDerPol"), 1.0, parameters={"mu": 1000.0},
                     solver={"method": "cvode_adams", "max_num_steps": 5})
    block.select_inputs(set())
    block.setup(0.0)
    try:
        with pytest.raises(errors.StepError, match="max_num_steps"):
            block.advance(0.0, 1.0)
    finally:
        block.close()


def test_validate_probe_finds_a_token_mismatch(me_libs, tmp_path: Path) -> None:
    """``validate`` instantiates once: a modelDescription token the binary does not know is an FmuError."""
    import zipfile

    from tests.cosim.me_fmus import model_description

    path = tmp_path / "bad.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", model_description("Dahlquist").replace("{me-Dahlquist}", "{me-Other}"))
        zf.write(me_libs["2.0"], f"binaries/{fmpy.platform}/me2.so")
    with pytest.raises(errors.FmuError, match="fmi2Instantiate .Model Exchange. returned NULL"):
        FmuBlock("bad", path, H).probe()


def test_same_inputs_same_numbers(me_fmu) -> None:
    """Determinism: two runs of the bouncing ball give the same outputs bit for bit."""
    runs = []
    for _ in range(2):
        block = FmuBlock("ball", me_fmu("BouncingBall", "3.0"), H)
        runs.append(_run_block(block, 3.0, None)[1])
        block.close()
    assert np.array_equal(runs[0], runs[1])
