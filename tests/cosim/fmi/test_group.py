"""Tests of cosim.fmi.group: runs of FMI 2.0 and 3.0 CS blocks read and stepped by one C call per phase,
against the master's Python path (``Master.native = False``), bit for bit and failure for failure."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import errors
from cosim.blocks import FunctionBlock
from cosim.fmi.block import FmuBlock
from cosim.fmi.group import library
from cosim.master import Master
from cosim.system import System


@pytest.fixture(params=["fmi2", "fmi3"])
def any_tiny(request):
    """The tiny FMU in FMI 2.0 and in FMI 3.0."""
    return request.getfixturevalue("tiny_fmu" if request.param == "fmi2" else "tiny3_fmu")


def _chain(fmu, a_params=None, b_params=None, observers=()):
    """src -> tiny a -> tiny b (a's x drives b's u), then a Python sink of b (not in the run)."""
    src = FunctionBlock("src", 0.01, {}, {"u": 2, "v": 1}, lambda t, _: {"u": [1.0, -0.5 * t], "v": 0.25})
    a = FmuBlock("a", fmu, 0.01, parameters={"k": 2.0, **(a_params or {})})
    b = FmuBlock("b", fmu, 0.01, parameters={"k": -1.5, **(b_params or {})})
    s = System([src, a, b], [("src.u", "a.u"), ("src.v", "a.v"), ("a.x", "b.u"), ("a.y", "b.v")])
    return s, list(observers)


def _run(fmu, native, **kw):
    s, observers = _chain(fmu, **kw)
    m = Master(s, 0.01, observers=observers)
    m.native = native
    try:
        r = m.run(n_steps=60)
    except errors.CosimError as exc:
        return m, exc.result, exc
    return m, r, None


def test_the_library_builds_and_a_run_of_fmus_is_called_natively(any_tiny):
    assert library() is not None
    m, r, exc = _run(any_tiny, True)
    assert exc is None and m.native_groups == [["a", "b"]]
    m2, r2, _ = _run(any_tiny, False)
    assert m2.native_groups == []
    assert r.values.tobytes() == r2.values.tobytes() and np.abs(r["b.x"][-1]).min() > 0.05


@pytest.mark.parametrize(
    "params",
    [
        {"b_params": {"fail_at": 0.25}},
        {"a_params": {"fail_at": 0.25}},
        {"b_params": {"nan_at": 0.3}},
        {"a_params": {"nan_at": 0.3}},
    ],
)
def test_a_failing_member_stops_the_run_as_on_the_python_path(any_tiny, params):
    _, r, exc = _run(any_tiny, True, **params)
    _, r2, exc2 = _run(any_tiny, False, **params)
    assert exc is not None and type(exc) is type(exc2) and str(exc) == str(exc2)
    assert r.values.tobytes() == r2.values.tobytes() and r.status == r2.status == "error"


def test_a_failing_observer_leaves_its_run_and_the_run_goes_on(any_tiny):
    """b observes (nothing reads it) and fails at 0.25 s: dropped, a and src go on."""
    kw = {"b_params": {"fail_at": 0.25}, "observers": ("b",)}
    m, r, exc = _run(any_tiny, True, **kw)
    _, r2, _ = _run(any_tiny, False, **kw)
    assert exc is None and r.status == "ok" and m.native_groups == [["a", "b"]]
    assert r.failed_blocks == r2.failed_blocks and [f["block"] for f in r.failed_blocks] == ["b"]
    assert np.array_equal(r.values, r2.values, equal_nan=True)
    assert np.isnan(r["b.x[1]"][-1]) and np.isfinite(r["a.x[1]"]).all()


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_termination_request_lets_the_rest_of_the_run_step(strict_fmus, tiny_fmu, tiny3_fmu, fmi):
    """The stair FMU asks to stop at 9 s (FMI 2.0 Discard + fmi2Terminated, FMI 3.0
    terminateSimulation); the tiny FMU after it in the run still steps to 9 s."""

    def run(native):
        stair = FmuBlock("stair", strict_fmus("stair", fmi), 0.1)
        tiny = FmuBlock("tiny", tiny_fmu if fmi == 2 else tiny3_fmu, 0.1, parameters={"k": 1.0, "x0": 2.0})
        m = Master(System([stair, tiny]), 0.1)
        m.native = native
        return m, m.run(n_steps=200)

    (m, r), (_, r2) = run(True), run(False)
    assert m.native_groups == [["stair", "tiny"]]
    assert r.status == r2.status == "terminated" and r.terminated == r2.terminated
    assert r.time[-1] == 9.0 and r.values.tobytes() == r2.values.tobytes()


def test_without_the_library_every_block_is_called_from_python(tiny_fmu, monkeypatch):
    from cosim.fmi import group as fmu_group

    monkeypatch.setattr(fmu_group, "library", lambda: None)
    m, r, exc = _run(tiny_fmu, True)
    _, r2, _ = _run(tiny_fmu, False)
    assert exc is None and m.native_groups == [] and r.values.tobytes() == r2.values.tobytes()


def test_the_environment_switches_the_compiled_loop_off(tiny_fmu, monkeypatch):
    monkeypatch.setenv("SLUNGLOAD_NATIVE_LOOP", "0")
    s, _ = _chain(tiny_fmu)
    m = Master(s, 0.01)
    m.run(n_steps=3)
    assert m.native is False and m.native_groups == []


def test_a_gcc_failure_leaves_the_python_path(tmp_path, monkeypatch):
    """A compiler that fails (here: a source that does not compile) gives no library, one warning."""
    from cosim.fmi import group as fmu_group
    from cosim.fmi import native

    (tmp_path / "fmu_group.c").write_text("this is not C\n")
    monkeypatch.setattr(native, "_HERE", tmp_path)
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.setattr(fmu_group, "_LIB", None)
    monkeypatch.setattr(fmu_group, "_TRIED", False)
    monkeypatch.setenv("SLUNGLOAD_BUILD_DIR", str(tmp_path / "build"))
    with pytest.warns(
        RuntimeWarning, match=r"(?s)fmu_group.c did not compile.*error.*every FMU block is called from Python"
    ):
        assert fmu_group.library() is None
    assert fmu_group.library() is None  # once per process: no second warning (warnings are errors)
    assert not list((tmp_path / "build").rglob("*.so"))
