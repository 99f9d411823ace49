"""Tests of native blocks (:meth:`cosim.blocks.Block.native_block`) in the master's compiled loop
and of several macro steps in one C call (:class:`cosim.fmu_group.StepRun`), against the
per-step compiled path (``Master.native_steps = False``) and the Python path (``Master.native =
False``): bit for bit, failure for failure, record, taps and listeners alike."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from cosim import errors
from cosim.blocks import PythonBlock
from cosim.fmu_block import FmuBlock
from cosim.master import Event, Master
from cosim.system import System

from .conftest import tiny3_model_description

HERE = Path(__file__).parent
H = 0.01
N = 60
PATHS = ("python", "per-step", "multi-step")


@pytest.fixture(scope="session")
def gain_lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    if shutil.which("gcc") is None:
        pytest.skip("gcc is needed to build the native test block")
    out = tmp_path_factory.mktemp("nativeblock") / "gain.so"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC", "-shared",
                    str(HERE / "nativeblock" / "gain.c"), "-o", str(out), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    lib.gain_step.restype = ctypes.c_int
    lib.gain_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p]
    return lib


class _GainCtx(ctypes.Structure):
    _fields_ = [("g", ctypes.c_double), ("fail_at", ctypes.c_double), ("nan_at", ctypes.c_double),
                ("calls", ctypes.c_long)]


class Gain(PythonBlock):
    """nativeblock/gain.c as a native block; its Python phase calls the same C through ctypes."""

    input_ports = {"x": 2, "c": 1}
    output_ports = {"u": 2}

    def __init__(self, name, step, lib, g=0.5, fail_at=1e300, nan_at=1e300):
        super().__init__(name, step, start={"c": 0.3})
        self.ctx = _GainCtx(g, fail_at, nan_at, 0)
        self._fn = lib.gain_step

    def native_block(self):
        return ctypes.cast(self._fn, ctypes.c_void_p).value, ctypes.addressof(self.ctx)

    def native_failed(self, code, t):
        raise errors.StepError(t, self.name, f"the gain refused, code {code}")

    def step(self, t, inputs):  # pragma: no cover - the master calls _call
        raise AssertionError("not called")

    def _call(self, t):
        rc = self._fn(ctypes.addressof(self.ctx), t, self.u.ctypes.data, self.y.ctypes.data)
        if rc:
            self.native_failed(rc, t)


class Tap:
    """The taps' contract (cosim.master.Master.taps): every flushed chunk is kept."""

    def __init__(self, indices, chunk):
        self.indices = np.asarray(indices, dtype=np.intp)
        self.buf = np.zeros((chunk, len(self.indices)))
        self.t = np.zeros(chunk)
        self.n = 0
        self.chunks: list[tuple[np.ndarray, np.ndarray]] = []

    def flush(self):
        self.chunks.append((self.t[: self.n].copy(), self.buf[: self.n].copy()))
        self.n = 0

    def rows(self):
        return (np.concatenate([c[0] for c in self.chunks]), np.concatenate([c[1] for c in self.chunks]))


def _system(fmu, gain_lib, gain=None, a=None, observer_fmu=None):
    """tiny a -> native gain -> a (a loop); optionally a tiny b observing the gain's output."""
    blocks = [FmuBlock("a", fmu, H, parameters={"k": 2.0, "x0": 1.0, **(a or {})}),
              Gain("gain", H, gain_lib, **(gain or {}))]
    conns = [("a.x", "gain.x"), ("gain.u", "a.u")]
    if observer_fmu is not None:
        blocks.append(FmuBlock("b", observer_fmu, H, parameters={"k": 1.0, "fail_at": 0.25}))
        conns.append(("gain.u", "b.u"))
    return System(blocks, conns)


def _run(path, fmu, gain_lib, n=N, taps=(), listen=False, progress=False, events=(), log_every=1, **kw):
    s = _system(fmu, gain_lib, **kw)
    m = Master(s, H, log_every=log_every, events=events, observers=("b",) if kw.get("observer_fmu") else ())
    m.native = path != "python"
    m.native_steps = path == "multi-step"
    seen: list = []
    if listen:
        m.listeners.append(lambda t, sig: seen.append((t, sig.copy())))
    taps = [Tap(idx, chunk) for idx, chunk in taps]
    m.taps.extend(taps)
    calls: list = []
    try:
        r = m.run(n_steps=n, progress=(lambda k, total: calls.append(k)) if progress else None)
        exc = None
    except errors.CosimError as e:
        r, exc = e.result, e
    return {"m": m, "r": r, "exc": exc, "seen": seen, "taps": taps, "progress": calls,
            "calls": s.blocks["gain"].ctx.calls}


@pytest.fixture(params=["fmi2", "fmi3"])
def loop_fmu(request, make_fmu, tiny3_lib, tmp_path):
    """The tiny FMU without feedthrough (its ``y`` no output of FMI 2.0, not depending on ``v`` in
    FMI 3.0): no exchange left to Python."""
    if request.param == "fmi2":
        return make_fmu(drop=("v", "y"))
    path = tmp_path / "tiny3.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", tiny3_model_description(feedthrough=False))
        zf.write(tiny3_lib, f"binaries/{fmpy.platform_tuple}/tiny3.so")
    return path


def _same(runs):
    """The three paths' runs agree bit for bit: record, status, error, timing counts."""
    ref = runs["python"]
    for other in (runs["per-step"], runs["multi-step"]):
        assert other["r"].status == ref["r"].status and other["r"].error == ref["r"].error
        assert np.array_equal(other["r"].values, ref["r"].values, equal_nan=True)
        assert other["r"].time.tobytes() == ref["r"].time.tobytes()
        assert other["r"].failed_blocks == ref["r"].failed_blocks
        assert type(other["exc"]) is type(ref["exc"]) and str(other["exc"]) == str(ref["exc"])
        for key in ("macro_steps", "block_steps", "fmu_steps"):
            assert getattr(other["r"].timing, key) == getattr(ref["r"].timing, key), key
        assert other["calls"] == ref["calls"]
    return ref


def test_a_native_block_joins_the_run_and_the_whole_loop_is_one_call(loop_fmu, gain_lib):
    runs = {p: _run(p, loop_fmu, gain_lib) for p in PATHS}
    ref = _same(runs)
    assert runs["python"]["m"].native_groups == []
    assert runs["per-step"]["m"].native_groups == [["a", "gain"]] == runs["multi-step"]["m"].native_groups
    assert runs["per-step"]["m"].native_steps_done == 0
    assert runs["multi-step"]["m"].native_steps_done == N   # the last point is the per-step loop's
    assert ref["r"].status == "ok" and ref["calls"] == N + 1
    x = ref["r"]["a.x[1]"]
    assert np.all(np.isfinite(x)) and np.ptp(x) > 0.1     # the loop moves


@pytest.mark.parametrize("kw", [{"gain": {"fail_at": 0.255}}, {"gain": {"nan_at": 0.3}},
                                {"a": {"fail_at": 0.25}}, {"a": {"nan_at": 0.3}}],
                         ids=["native-fails", "native-nan", "fmu-fails", "fmu-nan"])
def test_a_failure_in_the_middle_of_a_multi_step_call_is_the_per_step_one(loop_fmu, gain_lib, kw):
    runs = {p: _run(p, loop_fmu, gain_lib, taps=[([0, 2], 4)], **kw) for p in PATHS}
    ref = _same(runs)
    assert ref["r"].status == "error" and 20 < len(ref["r"].time) < N
    assert 0 < runs["multi-step"]["m"].native_steps_done < N
    if "fail_at" in kw.get("gain", {}):
        assert str(ref["exc"]) == "t = 0.26 s: block 'gain' failed: the gain refused, code 7"
    if "nan_at" in kw.get("gain", {}):
        assert isinstance(ref["exc"], errors.NumericalError) and "gain" in str(ref["exc"]) and "u[2]" in str(ref["exc"])
    for path in ("per-step", "multi-step"):  # the taps' rows up to the failure, flushed once more
        for a, b in zip(runs[path]["taps"][0].rows(), ref["taps"][0].rows()):
            assert a.tobytes() == b.tobytes()


def test_a_failing_observer_is_dropped_and_the_multi_step_calls_go_on(loop_fmu, gain_lib, make_fmu):
    runs = {p: _run(p, loop_fmu, gain_lib, observer_fmu=make_fmu(drop=("v", "y"))) for p in PATHS}
    ref = _same(runs)
    assert ref["r"].status == "ok" and [f["block"] for f in ref["r"].failed_blocks] == ["b"]
    assert runs["multi-step"]["m"].native_groups == [["a", "gain", "b"]]
    assert runs["multi-step"]["m"].native_steps_done == N
    assert np.isnan(ref["r"]["b.x[1]"][-1]) and np.isfinite(ref["r"]["a.x[1]"]).all()


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_termination_request_in_a_multi_step_call(strict_fmus, loop_fmu, gain_lib, fmi):
    """The stair FMU asks to stop at 9 s (FMI 2.0 Discard + fmi2Terminated, FMI 3.0
    terminateSimulation); the loop after it still steps to 9 s, which is the last point."""
    def run(path):
        stair = FmuBlock("stair", strict_fmus("stair", fmi), 0.1)
        s = _system(loop_fmu, gain_lib)
        for b in s.blocks.values():
            b.step_size = 0.1
        m = Master(System([stair, *s.blocks.values()], [("a.x", "gain.x"), ("gain.u", "a.u")]), 0.1)
        m.native, m.native_steps = path != "python", path == "multi-step"
        return m, m.run(n_steps=200)

    (m, r), (_, r2), (m3, r3) = run("multi-step"), run("python"), run("per-step")
    assert m3.native_steps_done == 0
    assert m.native_groups == [["stair", "a", "gain"]] and m.native_steps_done == 90
    assert r.status == r2.status == r3.status == "terminated" and r.terminated == r2.terminated == r3.terminated
    assert r.time[-1] == 9.0 and r.values.tobytes() == r2.values.tobytes() == r3.values.tobytes()
    assert r.timing.block_steps == r2.timing.block_steps == r3.timing.block_steps


def test_taps_take_every_step_whatever_the_record(loop_fmu, gain_lib):
    """Taps of chunk 7 at log_every 5: every step's signals, the same in every path, equal to the
    record of a run that records every step."""
    full = _run("python", loop_fmu, gain_lib)["r"]
    runs = {p: _run(p, loop_fmu, gain_lib, log_every=5, taps=[([0, 1], 7), ([3], 64)]) for p in PATHS}
    _same(runs)
    for path, run in runs.items():
        t, rows = run["taps"][0].rows()
        assert t.tobytes() == full.time.tobytes(), path
        assert rows.tobytes() == full.values[:, [0, 1]].tobytes(), path
        assert [len(c[0]) for c in run["taps"][0].chunks] == [7] * 8 + [5]   # 61 points
        t3, rows3 = run["taps"][1].rows()
        assert rows3[:, 0].tobytes() == full.values[:, 3].tobytes() and len(run["taps"][1].chunks) == 1
    assert len(runs["multi-step"]["r"].time) == N // 5 + 1


def test_listeners_progress_and_events_between_multi_step_calls(loop_fmu, gain_lib):
    """A listener (called at each recorded row), progress calls and an event on the gain's
    unconnected input: each is Python between two C calls, all as on the per-step path."""
    ev = [Event(0.2, "gain.c", -1.0), Event(0.41, "gain.c", 2.0)]
    runs = {p: _run(p, loop_fmu, gain_lib, n=400, listen=True, progress=True, events=ev, log_every=3)
            for p in PATHS}
    ref = _same(runs)
    for path in ("per-step", "multi-step"):
        run = runs[path]
        assert run["progress"] == ref["progress"] == list(range(0, 400, 4))
        assert [s[0] for s in run["seen"]] == [s[0] for s in ref["seen"]] == ref["r"].time.tolist()
        assert all(a[1].tobytes() == b[1].tobytes() for a, b in zip(run["seen"], ref["seen"]))
    assert runs["multi-step"]["m"].native_steps_done > 0.9 * 400
    c = ref["r"]["gain.c"]   # rows at 0, 0.03, ...: 0.3 before 0.2 s, -1 from 0.21 s, 2 from 0.42 s
    assert c[6] == 0.3 and c[7] == -1.0 and c[13] == -1.0 and c[14] == 2.0


def test_a_failing_native_observer_leaves_the_run_and_the_other_native_block_goes_on(loop_fmu, gain_lib):
    """A second native block watches a's state (an observer, listed before the loop's gain) and
    fails at 0.25 s: dropped, its outputs NaN, the loop's gain still called in C every step."""
    def run(path):
        a = FmuBlock("a", loop_fmu, H, parameters={"k": 2.0, "x0": 1.0})
        watch, gain = Gain("watch", H, gain_lib, fail_at=0.25), Gain("gain", H, gain_lib)
        s = System([a, watch, gain], [("a.x", "watch.x"), ("a.x", "gain.x"), ("gain.u", "a.u")])
        m = Master(s, H, observers=("watch",))
        m.native, m.native_steps = path != "python", path == "multi-step"
        return m, m.run(n_steps=N), (watch.ctx.calls, gain.ctx.calls)

    (m, r, calls), (_, r2, calls2), (m3, r3, calls3) = run("multi-step"), run("python"), run("per-step")
    assert m3.native_groups == m.native_groups and m3.native_steps_done == 0
    assert sorted(m.native_groups[0]) == ["a", "gain", "watch"] and m.native_steps_done == N
    assert r.failed_blocks == r2.failed_blocks == r3.failed_blocks and r.failed_blocks[0]["block"] == "watch"
    assert r.failed_blocks[0]["error"] == "t = 0.25 s: block 'watch' failed: the gain refused, code 7"
    assert np.array_equal(r.values, r2.values, equal_nan=True) and np.array_equal(r.values, r3.values, equal_nan=True)
    assert calls == calls2 == calls3 == (26, N + 1)
    assert np.isnan(r["watch.u[1]"][-1]) and np.isfinite(r["gain.u[1]"]).all()


@pytest.mark.parametrize("listen", [False, True])
@pytest.mark.parametrize("gain", [None, {"fail_at": 0.255}])
def test_the_record_grows_block_by_block_in_a_multi_step_call(loop_fmu, gain_lib, monkeypatch, listen, gain):
    """Record blocks of 7 rows (cosim.master._Record.BLOCK): the C call returns when a block is
    full and goes on in a new one; the record, the listeners' rows and a failure after several
    blocks are those of the per-step and the Python paths (61 rows: 9 blocks)."""
    import cosim.master

    monkeypatch.setattr(cosim.master._Record, "BLOCK", 7)
    runs = {p: _run(p, loop_fmu, gain_lib, listen=listen, gain=gain) for p in PATHS}
    ref = _same(runs)
    assert len(ref["r"].time) == (26 if gain else N + 1)
    assert runs["multi-step"]["m"].native_steps_done >= (25 if gain else N)
    if listen:
        for path in ("per-step", "multi-step"):
            assert [s[0] for s in runs[path]["seen"]] == ref["r"].time.tolist(), path
