"""Controller blocks: a scenario's controller is exactly the law of `controllers` in the loop."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import build_controller
from cosim import errors
from cosim.blocks import PythonBlock
from cosim.master import Master
from cosim.run.runner import run_scenario
from cosim.system import System

SCENARIO = """\
name: ctrl
simulation: {{duration: 0.2, step: 0.001}}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
system: {{remove: [estimator]}}
controller: {{name: {law}, step: 0.001, gains: {gains}}}
logging: {{rate: 1000}}
"""


@pytest.mark.parametrize(
    "law, preset, gains",
    [
        ("composite", "sim-fl", "{preset: sim-fl}"),
        ("superposition", "sim-pd", "{preset: sim-pd, slow: pd}"),
        ("lqr", "lqr", "{preset: lqr}"),
    ],
)
def test_block_commands_the_law_of_the_logged_state(tmp_path, fmus, law, preset, gains):
    sc = tmp_path / "c.yaml"
    sc.write_text(SCENARIO.format(law=law, gains=gains))
    r = run_scenario(sc, tmp_path / "out").result
    ctrl = build_controller(preset, law=law)
    q, qd = r["plant.q"], r["plant.qd"]
    cmd = np.column_stack([r["controller.F_x"], r["controller.F_y"], r["controller.tau_z"]])
    for k in (0, 50, 199):
        np.testing.assert_allclose(cmd[k], ctrl(r.time[k], q[k], qd[k]), rtol=1e-12, atol=1e-9)


def test_unknown_preset_is_a_scenario_error(tmp_path, fmus):
    sc = tmp_path / "c.yaml"
    sc.write_text(SCENARIO.format(law="composite", gains="{preset: nope}"))
    with pytest.raises(errors.ScenarioError, match="unknown gain preset 'nope'"):
        run_scenario(sc, tmp_path / "out")


DEFAULT = """\
name: native
simulation: {{duration: 0.3, step: 0.001}}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {{name: {law}, step: 0.001, gains: {gains}}}
logging: {{rate: 1000}}
"""


def _master(tmp_path, law="composite", gains="{preset: sim-fl}"):
    from cosim.scenario.assemble import assemble
    from cosim.scenario.load import load_scenario  # the scenario file's own folder: tmp_path

    sc = tmp_path / f"{law}.yaml"
    sc.write_text(DEFAULT.format(law=law, gains=gains))
    return assemble(load_scenario(sc)).master


@pytest.mark.parametrize(
    "law, gains",
    [
        ("composite", "{preset: sim-fl}"),
        ("composite", "{preset: sim-fl, K_is: [200, 200, 50], anti_windup: back-calculation}"),
        ("superposition", "{preset: sim-pd, slow: pd, K_is: [100, 100, 20]}"),
        ("osc", "{preset: crane-osc}"),
        ("lqr", "{preset: lqr}"),
    ],
)
def test_the_default_system_in_one_c_call_per_steps_is_the_python_path_bit_for_bit(tmp_path, fmus, law, gains):
    """Plant, actuator, estimator and the law (a native block): one compiled run, its macro
    steps in multi-step C calls; the same numbers as the per-step compiled path and as the
    master calling every block from Python (the law then through ctypes, its state shared)."""
    runs = {}
    for path in ("python", "per-step", "multi-step"):
        m = _master(tmp_path, law, gains)
        m.native, m.native_steps = path != "python", path == "multi-step"
        runs[path] = (m, m.run(n_steps=300))
    m, r = runs["multi-step"]
    assert m.native_groups == [["plant", "actuator", "estimator", "controller"]] and m.native_steps_done == 300
    assert runs["per-step"][0].native_groups == m.native_groups and runs["python"][0].native_groups == []
    for path in ("python", "per-step"):
        assert runs[path][1].values.tobytes() == r.values.tobytes(), path
    assert np.ptp(r["controller.F_x"]) > 1.0  # the law acts


def test_a_python_law_keeps_the_python_block_path_within_1e_12(tmp_path, fmus):
    """backend: python is no native block (the run of FMUs stops before it) and agrees with C."""
    gains = "{preset: sim-fl, K_is: [200, 200, 50]}"
    m_c, m_py = _master(tmp_path, gains=gains), _master(tmp_path, gains=gains[:-1] + ", backend: python}")
    r_c, r_py = m_c.run(n_steps=300), m_py.run(n_steps=300)
    assert m_py.native_groups == [["plant", "actuator", "estimator"]] and m_py.native_steps_done == 0
    cmd = ["controller.F_x", "controller.F_y", "controller.tau_z"]
    scale = max(1.0, float(np.abs(np.column_stack([r_c[c] for c in cmd])).max()))
    for c in cmd:
        np.testing.assert_allclose(r_py[c], r_c[c], rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("anti_windup", ["conditional", "back-calculation"])
def test_the_block_step_is_one_logic_for_both_interfaces_and_backends(anti_windup):
    """LawBlock.step (the mapping interface) and the master's hot path are the same C call for
    backend c, and the Python reference for backend python: over a run of states, realized
    wrenches and saturation flags (anti-windup on), equal bit for bit between the two
    interfaces and to 1e-12 between the backends, integrators included."""
    from slungload.control import LawBlock

    def block(backend):
        law = build_controller(
            "sim-fl", law="composite", gains={"K_is": [200.0, 200.0, 50.0]}, anti_windup=anti_windup, backend=backend
        )
        return LawBlock("controller", 0.001, law)

    rng = np.random.default_rng(3)
    hot, mapped, ref = block("c"), block("c"), block("python")
    assert hot.native_block() is not None and ref.native_block() is None
    u, y = np.full(18, np.nan), np.zeros(3)
    hot.bind(u, y)
    for k in range(40):
        q = 0.2 * rng.standard_normal(7)
        qd = 0.5 * rng.standard_normal(7)
        real = rng.standard_normal(3) * 50.0 if k % 5 else np.full(3, np.nan)
        sat = float(k % 3 == 0) if k % 7 else np.nan
        u[:7], u[7:14], u[14:17], u[17] = q, qd, real, sat
        hot._call(k * 0.001)
        inputs = {"q": q, "qd": qd, "u": real, "saturated": sat}
        out = mapped.step(k * 0.001, inputs)
        out_ref = ref.step(k * 0.001, inputs)
        assert [out["F_x"], out["F_y"], out["tau_z"]] == y.tolist()
        np.testing.assert_allclose(
            [out_ref[p] for p in ("F_x", "F_y", "tau_z")], y, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(y).max())
        )
    assert hot.law.integral.tolist() == mapped.law.integral.tolist() and np.abs(hot.law.integral).max() > 1e-4
    np.testing.assert_allclose(ref.law.integral, hot.law.integral, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("law, preset", [("composite", "sim-fl"), ("osc", "crane-osc")])
def test_a_failing_native_law_is_named_as_the_law_names_it(law, preset):
    """The C step's code becomes the law's own message (here: a NaN state, no positive definite
    mass matrix), on the hot path as a StepError naming the block and the time."""
    from slungload.control import LawBlock

    q = np.full(7, np.nan)
    with pytest.raises(np.linalg.LinAlgError) as direct:
        build_controller(preset, law=law).step(0.0, q, np.zeros(7), 0.001)
    b = LawBlock("controller", 0.001, build_controller(preset, law=law))
    u, y = np.zeros(18), np.zeros(3)
    u[:7] = q
    b.bind(u, y)
    with pytest.raises(errors.StepError) as hot:
        b._call(0.002)
    assert str(hot.value) == f"t = 0.002 s: block 'controller' failed: LinAlgError: {direct.value}"
    assert "not positive definite" in str(direct.value)
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite") as mapped:
        b.step(0.002, {"q": q, "qd": np.zeros(7), "u": np.zeros(3), "saturated": 0.0})
    assert str(mapped.value) == str(direct.value)


Q0 = [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
WRENCH = ["controller.F_x", "controller.F_y", "controller.tau_z"]


class _Held(PythonBlock):
    """q held at Q0, qd at zero: the law's integrator winds up step after step."""

    input_ports = {}
    output_ports = {"q": 7, "qd": 7}
    direct_feedthrough = False

    def step(self, t, inputs):
        return {"q": np.array(Q0), "qd": np.zeros(7)}


def _law(backend="c"):
    return build_controller("sim-fl", law="composite", gains={"K_is": [200.0, 200.0, 50.0]}, backend=backend)


def _held_master(block):
    s = System([_Held("src", block.step_size), block], [("src.q", "controller.q"), ("src.qd", "controller.qd")])
    return Master(s, block.step_size)


@pytest.mark.parametrize("backend", ["c", "python"])
def test_a_second_run_of_the_same_master_starts_the_law_from_zero(backend):
    """LawBlock.setup() resets the law (its integrator and, for backend c, the C step's command
    awaiting anti-windup), as every FMU block restarts at setup(t0): a second run of the same
    Master, and a run of a new Master on the same blocks, are the first bit for bit."""
    from slungload.control import LawBlock

    b = LawBlock("controller", 0.001, _law(backend))
    m = _held_master(b)
    r1 = m.run(n_steps=200)
    z1 = b.law.integral
    assert np.abs(z1).max() > 1e-3  # the integrator moved
    r2 = m.run(n_steps=200)
    r3 = _held_master(b).run(n_steps=200)
    assert b.law.integral.tolist() == z1.tolist()
    for c in WRENCH:
        assert r2[c].tobytes() == r1[c].tobytes(), c
        assert r3[c].tobytes() == r1[c].tobytes(), c


def test_the_c_law_integrates_over_the_block_step_it_has_when_it_runs():
    """The C step's context is configured at setup() with the block's step_size as it is then:
    a block whose step_size was set after construction integrates as one built with it."""
    from slungload.control import LawBlock

    moved = LawBlock("controller", 0.001, _law())
    moved.step_size = 0.002
    fresh = LawBlock("controller", 0.002, _law())
    r_moved, r_fresh = _held_master(moved).run(n_steps=100), _held_master(fresh).run(n_steps=100)
    assert np.abs(fresh.law.integral).max() > 1e-3
    assert moved.law.integral.tolist() == fresh.law.integral.tolist()
    for c in WRENCH:
        assert r_moved[c].tobytes() == r_fresh[c].tobytes(), c
