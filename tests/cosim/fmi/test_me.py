"""Model Exchange FMUs as blocks: agreement with fmpy.simulate_fmu, events, termination, strictness, closed loop."""

from __future__ import annotations

import ctypes
import itertools
from pathlib import Path

import fmpy
import numpy as np
import pytest

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.fmi.block import FmuBlock
from cosim.fmi.me import solver_options
from cosim.master import Master
from cosim.system import System
from tests.cosim.me_fmus import compile_me, pack_me_fmu

H = 0.01  # communication step = fmpy's output interval
RTOL = 1e-5  # fmpy's default relative tolerance, ours too
# Agreement bound with fmpy (same CVODE, same tolerances, same max_step). Measured max
# |ours - fmpy| (both FMI versions): BouncingBall h 1.4e-14, v 4.9e-13 (bounce times 4.1e-14 s
# apart); Dahlquist x 3.7e-15; VanDerPol x0 4.8e-15, x1 8.4e-15; Stair 0; Feedthrough y 4.4e-16,
# x 1.1e-16; Sampled with changing inputs x 1.1e-11; bounce / reset / crossing counts equal. The
# bound is 200 times the largest held-input figure: a restart missed or moved, a wrong reinit state,
# an event a step late all move the outputs by 1e-6 or more.
BOUND = 1e-10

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
    if model == "Stair":
        # fmpy integrates past nextEventTime (no CVODE stop time), which the strict Stair refuses;
        # our block, checked, never does
        start["check_time"] = 0
    ref = fmpy.simulate_fmu(
        str(path), stop_time=stop, output_interval=H, relative_tolerance=RTOL, start_values=start, record_events=False
    )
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


# the inputs of the comparison below: piecewise constant, jumping at communication points
# (time, u continuous, ud discrete Real, ni discrete Integer)
INPUT_STEPS = (
    (0.0, 0.2, 0.0, 0),
    (1.0, 1.5, 0.0, 0),
    (2.5, -0.5, 0.3, 0),
    (4.0, -0.5, 0.3, 2),
    (5.5, 1.0, -1.0, -1),
    (7.3, 0.4, -1.0, -1),
)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_agrees_with_fmpy_with_changing_inputs(me_fmu, version: str) -> None:
    """Sampled (x' = u + ud + ni - x) with its continuous input u and its discrete inputs ud (Real)
    and ni (Integer) jumping during the run, alone and together: the restarts and the Event Mode
    sets agree with fmpy, whose jumps in an ``input`` table are input events (Event Mode, the new
    values, a solver reset at the jump).

    Measured max |ours - fmpy|: x 1.1e-11 (both versions), within BOUND. The model has no event indicator: with one,
    fmpy's root function re-applies the input at the restart time with its value before the jump,
    so fmpy's first step after a jump uses the old input (Feedthrough: 9e-5 from the exact solution).
    """
    stop = 10.0
    path = me_fmu("Sampled", version)
    block = FmuBlock("m", path, H, solver={"max_step": stop / 50})
    block.select_inputs({"u", "ud", "ni"})
    block.setup(0.0)
    at = [block.inputs.index(n) for n in ("u", "ud", "ni")]
    n = round(stop / H)
    ys = []
    try:
        for k in range(n + 1):
            t = k * H
            block.u[at] = [row for row in INPUT_STEPS if row[0] <= t + 1e-9][-1][1:]
            block.read_state_outputs(t)
            block.exchange(t)
            ys.append(block.y.copy())
            if k < n:
                block.advance(t, H)
        events = block.events
    finally:
        block.close()
    y = np.array(ys)
    rows = [INPUT_STEPS[0]]
    for before, after in itertools.pairwise(INPUT_STEPS):
        rows += [(after[0], *before[1:]), after]  # a repeated time is a jump in fmpy's input table
    rows.append((stop, *INPUT_STEPS[-1][1:]))
    signal = np.array(rows, dtype=[("time", np.float64), ("u", np.float64), ("ud", np.float64), ("ni", np.int32)])
    ref = fmpy.simulate_fmu(
        str(path), stop_time=stop, output_interval=H, relative_tolerance=RTOL, input=signal, record_events=False
    )
    assert len(ref) == n + 1
    x = y[:, block.outputs.index("x")]
    diff = np.max(np.abs(x - ref["x"]))
    assert diff <= BOUND, f"FMI {version} x: max |ours - fmpy| = {diff:.3g} > {BOUND}"
    # the discrete inputs changed at 2.5, 4.0 and 5.5 s: one Event Mode each (ud and ni together at 5.5)
    assert events["input"] == 3
    assert y[-1, block.outputs.index("entries")] == 3
    # and they acted: at 10 s x relaxes towards u + ud + ni = -1.6
    assert x[-1] == pytest.approx(-1.6 + (x[730] + 1.6) * np.exp(-2.7), abs=1e-4)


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


def test_fmi3_array_input(me_fmu) -> None:
    """An FMI 3.0 Float64 array input w (dimension 3): read back with nValues = 3 elements, not one
    per variable (the strict FMU refuses a mismatch). x' = w1 + 2 w2 + 3 w3 - x with w = (1, 2, 3):
    x = 14 (1 - e^-t); w = (0, 0, 1) from 1 s restarts the solver: x = 3 + (x(1) - 3) e^-(t - 1)."""
    block = FmuBlock("s", me_fmu("Sampled", "3.0"), 0.1)
    assert block.inputs[:3] == ["w[1]", "w[2]", "w[3]"] or {"w[1]", "w[2]", "w[3]"} <= set(block.inputs)
    block.select_inputs({"w[1]", "w[2]", "w[3]"})
    block.setup(0.0)
    at = [block.inputs.index(f"w[{k}]") for k in (1, 2, 3)]
    xi = block.outputs.index("x")
    try:
        for k in range(20):
            t = k * 0.1
            block.u[at] = (1.0, 2.0, 3.0) if k < 10 else (0.0, 0.0, 1.0)
            block.read_state_outputs(t)
            if k == 10:
                x1 = float(block.y[xi])
                assert x1 == pytest.approx(14 * (1 - np.exp(-1.0)), rel=1e-4)  # rtol 1e-5: measured 2e-6
            block.advance(t, 0.1)
        block.read_state_outputs(2.0)
        assert float(block.y[xi]) == pytest.approx(3 + (x1 - 3) * np.exp(-1.0), rel=1e-4)
    finally:
        block.close()


def test_discard_from_derivatives_retries_a_smaller_step(me_fmu) -> None:
    """getDerivatives returns Discard once (the first time it sees x > 0.5): CVODE retries with a
    smaller step (a recoverable failure) and the run goes on; x' = 1 - x, x = 1 - e^-t."""
    for version in ("2.0", "3.0"):
        block = FmuBlock("s", me_fmu("Sampled", version), 0.5, parameters={"x_discard": 0.5})
        block.select_inputs({"u"})
        block.setup(0.0)
        block.u[block.inputs.index("u")] = 1.0
        try:
            for k in range(4):
                block.advance(k * 0.5, 0.5)
            block.read_state_outputs(2.0)
            assert float(block.y[block.outputs.index("discards")]) == 1.0
            assert block._adapter.solver.retries == 1
            assert float(block.y[block.outputs.index("x")]) == pytest.approx(1 - np.exp(-2.0), rel=1e-4)
        finally:
            block.close()


def test_discrete_real_input_only_in_event_mode(me_fmu) -> None:
    """ud is a discrete Real input: the strict FMU refuses it in Continuous-Time Mode; the block
    sets it in Event Mode, only when it changed, together with the Integer input ni."""
    for version in ("2.0", "3.0"):
        block = FmuBlock("s", me_fmu("Sampled", version), 0.1)
        block.select_inputs({"u", "ud", "ni"})
        block.setup(0.0)
        iu, iud, ini = (block.inputs.index(n) for n in ("u", "ud", "ni"))
        try:
            for k in range(10):
                block.u[iu] = 0.1 * k  # continuous: set every step, never an Event Mode
                block.u[iud] = 1.0 if k >= 3 else 0.0
                block.u[ini] = 2 if k >= 3 else 0
                block.advance(k * 0.1, 0.1)
            block.read_state_outputs(1.0)
            assert block.events["input"] == 1 and block.y[block.outputs.index("entries")] == 1
        finally:
            block.close()


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_discrete_feedthrough_input_set_before_the_output_is_read(
    me_libs, tmp_path: Path, monkeypatch, version: str
) -> None:
    """Sampled declared with x depending on the discrete input ud (feedthrough): the exchange
    phase stages ud and the output read that follows applies it first, in one Event Mode at the
    communication point; the step after it has nothing left to set."""
    import dataclasses
    import zipfile

    from tests.cosim import me_fmus

    variables, z = me_fmus.MODELS["Sampled"]
    ft = tuple(dataclasses.replace(v, depends=("ud", "x")) if v.name == "x" else v for v in variables)
    monkeypatch.setitem(me_fmus.MODELS, "SampledFt", (ft, z))
    path = tmp_path / "ft.fmu"
    fmi3 = version.startswith("3")
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr(
            "modelDescription.xml",
            me_fmus.model_description("SampledFt", version).replace("{me-SampledFt}", "{me-Sampled}"),
        )
        zf.write(me_libs[version], f"binaries/{fmpy.platform_tuple if fmi3 else fmpy.platform}/me{version[0]}.so")
    block = FmuBlock("s", path, 0.1)
    assert block.feedthrough["x"] == frozenset({"ud"})
    block.select_inputs({"ud"})
    block.setup(0.0)
    try:
        for k in range(10):
            t = k * 0.1
            block.u[block.inputs.index("ud")] = 1.0 if k >= 3 else 0.0
            block.read_state_outputs(t)
            block.exchange(t)
            assert block.events["input"] == (k >= 3)
            block.advance(t, 0.1)
        block.read_state_outputs(1.0)
        block.exchange(1.0)  # x is a feedthrough output now: read in the exchange phase
        assert block.y[block.outputs.index("entries")] == 1 and block.events["input"] == 1
        assert float(block.y[block.outputs.index("x")]) == pytest.approx(1 - np.exp(-0.7), rel=1e-4)
    finally:
        block.close()


def test_nominals_changed_refreshes_the_absolute_tolerance(me_fmu) -> None:
    """At Dahlquist's first reset its state's nominal becomes 100 (nominalsOfContinuousStatesChanged):
    CVODE's error weights 1 / (rtol |x| + atol) follow, atol = rtol * 100 = 1e-3."""
    block = FmuBlock("d", me_fmu("Dahlquist"), 0.1, parameters={"x_reset": 0.3, "x_nominal": 100.0})
    block.select_inputs(set())
    block.setup(0.0)
    ri = block.outputs.index("resets")
    try:
        k = 0
        while True:
            block.advance(k * 0.1, 0.1)
            k += 1
            block.read_state_outputs(k * 0.1)
            if block.y[ri] >= 1:
                break
            assert 1 / block._adapter.solver.error_weights()[0] <= 2e-5  # rtol (|x| + 1), x <= 1
        block.advance(k * 0.1, 0.1)
        assert 1 / block._adapter.solver.error_weights()[0] >= 1e-3
    finally:
        block.close()


def test_step_ends_at_the_communication_point(me_fmu) -> None:
    """A bounce located within round-off (1e-10 relative) before t_end ends the integration there;
    the FMU's time, at which the outputs are read, is t_end exactly, not the bounce time."""

    def run(h2: float) -> tuple[list[float], float, float]:
        block = FmuBlock("ball", me_fmu("BouncingBall"), 0.3)
        block.select_inputs(set())
        block.setup(0.0)
        a = block._adapter
        hits: list[float] = []
        orig = a._event
        a._event = lambda t: (hits.append(t), orig(t))[1]
        try:
            # the same internal steps up to the bounce whatever h2 is (CVODE picks its first step
            # from the first output time, 0.3 s, and then steps past each output time)
            block.advance(0.0, 0.3)
            block.advance(0.3, h2)
            return hits, a.time, float(a.get_values("Real", [0], 1)[0])
        finally:
            block.close()

    hits, _, _ = run(0.2)
    t_hit = hits[0]
    t_end = 0.3 + ((t_hit - 0.3) + 1e-10 * t_hit)
    hits2, time, fmu_time = run(t_end - 0.3)
    assert len(hits2) == 1 and hits2[0] == pytest.approx(t_hit, abs=1e-13) and hits2[0] < t_end  # measured 1.2e-14
    assert time == fmu_time == t_end


def test_cvode_failing_part_way_frees_what_it_allocated(monkeypatch) -> None:
    """CVodeSVtolerances refuses atol < 0 after the context, vectors and CVODE memory exist: the error
    names it, free() runs at once without raising, and releases every handle allocated."""
    import gc
    import sys

    from cosim.fmi.me import Cvode, SolverOptions

    unraisable: list = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    seen: list = []
    orig = Cvode.free
    handles = ("mem", "ctx", "x", "abstol", "A", "LS")

    def spy(self: Cvode) -> None:
        before = {h: getattr(self, h, None) is not None for h in handles}
        orig(self)
        seen.append((before, {h: getattr(self, h, None) is not None for h in handles}))

    monkeypatch.setattr(Cvode, "free", spy)
    with pytest.raises(errors.FmuError, match="CVodeSVtolerances failed"):
        Cvode(1, 0, lambda *a: None, lambda *a: None, 0.0, np.ones(1), np.ones(1), SolverOptions(atol=-1.0))
    gc.collect()
    assert unraisable == []
    before, after = seen[0]
    assert before == {"mem": True, "ctx": True, "x": True, "abstol": True, "A": False, "LS": False}
    assert not any(after.values())


def test_cvode_error_message_is_this_calls(me_fmu) -> None:
    """A CVODE failure reports its own message, not one left from an earlier call."""
    block = FmuBlock(
        "vdp", me_fmu("VanDerPol"), 1.0, parameters={"mu": 1000.0}, solver={"method": "cvode_adams", "max_num_steps": 5}
    )
    block.select_inputs(set())
    block.setup(0.0)
    solver = block._adapter.solver
    sd = solver._sd

    class FailingCvode:  # CVode failing without calling the error handler
        def __getattr__(self, name: str):
            return getattr(sd, name)

        @staticmethod
        def CVode(*_a):
            return -1

    try:
        with pytest.raises(errors.StepError, match="max_num_steps"):
            block.advance(0.0, 1.0)
        assert "mxstep" in solver._sun_error[2]
        solver._sd = FailingCvode()
        with pytest.raises(RuntimeError) as exc:
            solver.step(2.0)
        assert "mxstep" not in str(exc.value)
    finally:
        solver._sd = sd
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
                    4.0 + float(block.y[block.outputs.index("x")]), abs=1e-12
                )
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
        with pytest.raises(errors.WiringError, match="'level' is fixed"):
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


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_strict_fmu_refuses_time_beyond_next_event(me_fmu, tmp_path: Path, version: str) -> None:
    """Stair announces nextEventTime = 1 s: setTime(1.5) in Continuous-Time Mode is refused."""
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    path = me_fmu("Stair", version)
    md = fmpy.read_model_description(str(path))
    d = fmpy.extract(str(path), unzipdir=str(tmp_path / "s"))
    messages: list[str] = []
    if version == "2.0":
        fmu = FMU2Model(guid=md.guid, unzipDirectory=d, modelIdentifier="me2", instanceName="s")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        assert fmu.newDiscreteStates()[4:] == (True, 1.0)
        fmu.enterContinuousTimeMode()
        assert fmu.dll.fmi2SetTime(fmu.component, ctypes.c_double(1.0)) == 0
        assert fmu.dll.fmi2SetTime(fmu.component, ctypes.c_double(1.5)) == 3
    else:
        fmu = FMU3Model(guid=md.guid, unzipDirectory=d, modelIdentifier="me3", instanceName="s")
        fmu.instantiate(logMessage=lambda env, st, cat, msg, into=messages: into.append(msg.decode()))
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        assert fmu.updateDiscreteStates()[4:] == (True, 1.0)
        fmu.enterContinuousTimeMode()
        assert fmu.dll.fmi3SetTime(fmu.component, ctypes.c_double(1.0)) == 0
        assert fmu.dll.fmi3SetTime(fmu.component, ctypes.c_double(1.5)) == 3
        assert any("beyond nextEventTime" in m for m in messages)
    fmu.freeInstance()


def test_event_iteration_must_finish(me_fmu, tmp_path: Path) -> None:
    """Leaving Event Mode while newDiscreteStatesNeeded is true is refused by the strict FMU."""
    from fmpy.fmi2 import FMU2Model, fmi2EventInfo

    path = me_fmu("Stair")
    md = fmpy.read_model_description(str(path))

    def in_event_mode(name: str) -> FMU2Model:
        fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=fmpy.extract(str(path), unzipdir=str(tmp_path / name)),
            modelIdentifier="me2",
            instanceName=name,
        )
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        return fmu

    fmu = in_event_mode("s")
    assert fmu.dll.fmi2EnterContinuousTimeMode(fmu.component) == 3  # no newDiscreteStates yet
    fmu.freeInstance()
    fmu = in_event_mode("t")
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
    # exactly, with u_k held over each step: x_{k+1} = u_k + (x_k - u_k) e^-H. CVODE restarts at
    # every step (u changes): each step's error is below its local tolerance rtol (1 + |x|)
    # (measured: 0.81 of it at most); over the 200 steps they add up to 9.0e-4 (measured)
    x = result["plant.x"]
    local = np.abs(x[1:] - (u[:-1] + (x[:-1] - u[:-1]) * np.exp(-H)))
    assert np.all(local <= RTOL * (1 + np.abs(x[1:])))
    exact = [x[0]]
    for k in range(len(u) - 1):
        exact.append(u[k] + (exact[-1] - u[k]) * np.exp(-H))
    np.testing.assert_allclose(x, exact, rtol=0, atol=1e-3)
    # and the hold lags the ramp u = t by H / 2: x = t - 1 + e^-t - (H / 2)(1 - e^-t) + O(H^2)
    # (the O(H^2) term is 7.2e-6 here; with the 9.0e-4 above, 9.1e-4 in all)
    np.testing.assert_allclose(x, t - 1 + np.exp(-t) - H / 2 * (1 - np.exp(-t)), rtol=0, atol=1e-3)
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
    from cosim.run.runner import run_scenario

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
    # Stair's default check_time: setTime beyond nextEventTime is an error; CVODE's stop time at the
    # pending time event keeps every evaluation before it (without, 1.8 s past it with h = 0.5 s)
    assert result["stair.counter"][-1] == 10 and result["stair.counter"][-2] == 9


def test_solver_failure_is_a_step_error(me_fmu) -> None:
    """Too few internal steps allowed for a stiff VanDerPol (mu = 1000) step: a StepError naming the option."""
    block = FmuBlock(
        "vdp", me_fmu("VanDerPol"), 1.0, parameters={"mu": 1000.0}, solver={"method": "cvode_adams", "max_num_steps": 5}
    )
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
