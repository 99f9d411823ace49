"""The controller FMU (``slungload export-controller``): contract, law, closed loops in our master
and in OSP libcosim."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim import errors
from cosim.run import cli
from cosim.run.runner import run_scenario
from slungload.control import LawBlock
from slungload.export_controller import export_controller

SATURATING = """name: integral_saturating
description: superposition, slow PD with integral action, back-calculation, wind; the actuators saturate
simulation: {duration: 1.5, step: 0.001}
parameters:
  plant.m_load: 5.0
initial_state:
  q: [0.3, 0.35, 0.2, 0.0, 0.0, -0.2, -0.25]
controller:
  name: superposition
  step: 0.001
  gains: {preset: sim-pd-integral, K_pm: [3000, 3200], anti_windup: back-calculation, tracking_time: 0.2,
          reference: [0.05, 0, 0, 0, 0, 0, 0]BACKEND}
  nominal: {m_load: 3.0}
disturbances:
  - {body: platform, profile: ramp, value: [5.0, 5.0, 0.0], start: 0.3, duration: 0.5}
logging: {rate: 1000}
"""
DEFAULT = (Path(__file__).resolve().parents[3] / "slungload" / "default_scenario.yaml").read_text()
SIGNALS = ("plant.q", "plant.qd", "actuator.u", "actuator.F_motor")


def _scenario(folder: Path, text: str, name: str, fmu: str | None = None, extra: str = "") -> Path:
    path = folder / f"{name}.yaml"
    body = text.replace("BACKEND", "")
    if fmu is not None:
        body += f"system:\n  blocks:\n    controller: {{fmu: {fmu}{extra}}}\n"
    path.write_text(body)
    return path


def test_export_has_the_python_blocks_ports_and_the_scenarios_values(tmp_path):
    scen = _scenario(tmp_path, SATURATING, "sat")
    for fmi in (2, 3):
        done = export_controller(scen, tmp_path / f"c{fmi}.fmu", fmi=fmi)
        assert validate_fmu(str(done.path)) == []
        md = read_model_description(str(done.path))
        assert md.fmiVersion == f"{fmi}.0" and md.coSimulation.modelIdentifier == "controller"
        ports = {v.name: v for v in md.modelVariables}  # scalars in both versions
        ins = sorted(n for n, v in ports.items() if v.causality == "input")
        outs = sorted(n for n, v in ports.items() if v.causality == "output")
        block = LawBlock("controller", 0.001, None)
        assert ins == sorted(block.inputs) and outs == sorted(block.outputs) == ["F_x", "F_y", "tau_z"]
        # outputs are direct feedthrough of every input
        deps = {len(u.dependencies) for u in md.outputs}
        assert deps == {18}  # q, qd, u, saturated
        assert (done.law, done.slow, done.integral) == ("superposition", "pd", True)
        p = done.parameters
        assert p["approach"] == 1 and p["slow_pd"] is True and p["anti_windup"] == 1
        assert p["K_pm"] == (3000.0, 0.0, 0.0, 3200.0) and p["m_load"] == 3.0
        assert p["q_ref"][0] == 0.05 and p["tracking_time"] == 0.2


def test_export_refuses_osc_and_lqr_naming_the_law(tmp_path):
    scen = _scenario(tmp_path, DEFAULT.replace("name: composite", "name: osc").replace("sim-fl", "crane-osc"), "osc")
    with pytest.raises(errors.ScenarioError, match="law 'osc' cannot be exported as an FMU"):
        export_controller(scen, tmp_path / "c.fmu")
    bad = _scenario(tmp_path, DEFAULT.replace("preset: sim-fl", "preset: sim-fl, K_ps: [1, 2]"), "bad")
    with pytest.raises(errors.ScenarioError, match="gain K_ps: expected 3 diagonal entries"):
        export_controller(bad, tmp_path / "c.fmu")


def _max_diff(a, b):
    return max(float(np.max(np.abs(a.result[s] - b.result[s]))) for s in SIGNALS)


@pytest.mark.parametrize("fmi", [2, 3])
def test_controller_fmu_in_our_master_follows_the_python_controller(tmp_path, fmi):
    """Integral action, back-calculation, saturation: the FMU run equals the Python block's run."""
    py = run_scenario(_scenario(tmp_path, SATURATING, "py"), tmp_path / "py")
    ref = run_scenario(_scenario(tmp_path, SATURATING.replace("BACKEND", ", backend: python"), "ref"), tmp_path / "ref")
    export_controller(tmp_path / "py.yaml", tmp_path / "ctrl.fmu", fmi=fmi)
    fmu = run_scenario(_scenario(tmp_path, SATURATING, "fmu", "ctrl.fmu"), tmp_path / "fmu")
    assert fmu.result.status == "ok" and fmu.result.time[-1] == 1.5
    sat = fmu.result["actuator.saturated"]
    assert 0.02 < sat.mean() < 0.98  # the anti-windup has work to do
    assert np.ptp(fmu.result["plant.q[1]"]) > 0.2
    # the same C law, called in the same order: bit for bit the C backend's run ...
    assert _max_diff(fmu, py) == 0.0
    # ... and within 1e-9 of the Python reference implementation's
    assert _max_diff(fmu, ref) <= 1e-9


def test_cli_exports_the_default_law_which_replaces_the_python_block(tmp_path, capsys):
    short = DEFAULT.replace("duration: 20.0", "duration: 1.0").replace("rate: 50", "rate: 1000")
    scen = _scenario(tmp_path, short, "default")
    assert cli.main(["export-controller", str(scen), str(tmp_path / "ctrl.fmu")]) == 0
    assert "FMI 2 Co-Simulation FMU of the composite law (slow fl)" in capsys.readouterr().out
    assert cli.main(["export-controller", str(scen), str(tmp_path / "fmi3" / "ctrl.fmu"), "--fmi", "3"]) == 0
    py = run_scenario(scen, tmp_path / "py")
    fmu = run_scenario(_scenario(tmp_path, short, "fmu", "fmi3/ctrl.fmu"), tmp_path / "fmu")
    assert _max_diff(fmu, py) == 0.0 and np.ptp(py.result["plant.q[1]"]) > 0.05
    osc = _scenario(tmp_path, short.replace("name: composite", "name: lqr").replace("sim-fl", "lqr"), "lqr")
    assert cli.main(["export-controller", str(osc), str(tmp_path / "x.fmu")]) == 2
    assert "law 'lqr' cannot be exported" in capsys.readouterr().err


ALL_FMU = """name: all_fmu
description: plant, actuator and the controller FMU; at rest at t0, wind from t0 (the actuators saturate)
simulation: {duration: 3.0, step: 0.001}
controller: {name: composite, step: 0.001, gains: {preset: sim-pd-integral}}
events:
  - {at: 0.0, set: {'plant.F_wind_platform[1]': 45.0, 'plant.F_wind_load[2]': -6.0}}
logging: {rate: 1000}
"""


def _libcosim_q(ssp: Path, n_steps: int, wind: dict) -> np.ndarray:
    """Run ``ssp`` in libcosim with the plant inputs ``wind`` set from the start; q after each step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp))  # step: the SSD's OSP FixedStepAlgorithm, in s
    idx, act, ctl = (ex.slave_index_from_instance_name(n) for n in ("plant", "actuator", "controller"))
    refs = {i: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for i in (idx, act, ctl)}
    for name, value in wind.items():
        ex.real_initial_value(idx, refs[idx][name], value)
    ex.real_initial_value(ctl, refs[ctl]["saturated"], 0.0)  # the actuator's flag at rest
    vrs = [refs[idx][f"q[{i}]"] for i in range(1, 8)]
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    # libcosim connects no Boolean output to a Real input: the actuator's flag goes to the
    # controller's Real 'saturated' through an override after each step, as a connection would
    over = CosimManipulator.create_override()
    ex.add_manipulator(over)
    rows = []
    for _ in range(n_steps):
        assert ex.step()
        rows.append(obs.last_real_values(idx, vrs))
        sat = obs.last_boolean_values(act, [refs[act]["saturated"]])[0]
        over.slave_real_values(ctl, [refs[ctl]["saturated"]], [1.0 if sat else 0.0])
    return np.array(rows)


@pytest.mark.slow
def test_all_fmu_loop_runs_in_libcosim_like_in_our_master(tmp_path):
    """Plant + actuator + controller FMUs in OSP libcosim and in our master.

    libcosim's fixed-step algorithm reads every output after ``doStep`` (each connection one
    step late), so our master runs the controller FMU with ``feedthrough: false`` for the
    comparison; and it propagates start values through the connections before the first step,
    which ours does not: the loop starts at rest at the reference (everything zero, so the two
    agree there) and the wind, on from t0, moves it.
    """
    pytest.importorskip("libcosimpy", reason="libcosimpy (OSP libcosim) is not installed: pip install libcosimpy")
    from cosim.ssp.export import export_ssp

    export_controller(_scenario(tmp_path, ALL_FMU, "py"), tmp_path / "ctrl.fmu")
    text = ALL_FMU + "system:\n  remove: [estimator]\n  blocks:\n    controller: {fmu: ctrl.fmu, feedthrough: false}\n"
    scen = tmp_path / "all_fmu.yaml"
    scen.write_text(text)
    ours = run_scenario(scen, tmp_path / "o")
    ssp = export_ssp(scen, tmp_path / "all_fmu.ssp")
    assert set(ssp.components) == {"plant", "actuator", "controller"}
    # the Boolean flag to the controller's Real input has no SSP connection: the export leaves it out
    with zipfile.ZipFile(ssp.path) as zf:
        assert 'startConnector="saturated"' not in zf.read("SystemStructure.ssd").decode()
    assert any("actuator.saturated -> controller.saturated" in line for line in ssp.left_out)
    theirs = _libcosim_q(ssp.path, 3000, {"F_wind_platform[1]": 45.0, "F_wind_load[2]": -6.0})
    q = np.column_stack([ours.result[f"plant.q[{i}]"] for i in range(1, 8)])[1:]
    assert q.shape == theirs.shape == (3000, 7)
    assert np.ptp(q[:, 0]) > 0.05 and 0.01 < ours.result["actuator.saturated"].mean() < 0.99, ours.result[
        "actuator.saturated"
    ].mean()
    # libcosim passes each step as t_(k+1) - t_k in doubles (its time is integer nanoseconds), so
    # h differs from 0.001 in the last bits at some steps; the trajectories agree to rounding
    assert np.max(np.abs(theirs - q)) <= 1e-12


def test_export_replaces_a_symlink_at_the_output_path_and_leaves_its_target(tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    out = tmp_path / "c.fmu"
    out.symlink_to(target)
    done = export_controller(_scenario(tmp_path, SATURATING, "sat"), out)
    assert target.read_text() == "keep me"
    assert not done.path.is_symlink() and validate_fmu(str(done.path)) == []
