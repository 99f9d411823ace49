"""Tests of cosim.run.runner and the command line: scenario runs, files, failures, determinism."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from cosim import errors, plugins
from cosim.blocks import FunctionBlock
from cosim.observe.kpi import FullRateRecorder
from cosim.observe.mcaplog import STATUS_TOPIC, McapLogger, read_mcap, result_from_log
from cosim.run import cli
from cosim.run.runner import recover_run, run_scenario, validate_scenarios
from cosim.scenario.assemble import missing_requirements
from cosim.scenario.load import load_scenario
from cosim.scenario.registry import register_controller

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def _write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture(autouse=True)
def _plant(plant_fmu):
    """Every test here needs the plant built (the session fixture builds it once)."""
    return plant_fmu


@pytest.mark.parametrize("scenario", sorted(p.name for p in SCENARIOS.glob("*.yaml")))
def test_shipped_scenarios_pass_their_expectations(scenario, tmp_path):
    missing = missing_requirements(load_scenario(SCENARIOS / scenario).data.get("requires", []))
    if missing:
        pytest.skip(f"optional extra not installed: {', '.join(missing)}")
    outcome = run_scenario(SCENARIOS / scenario, tmp_path / "out", plots=False)
    assert outcome.ok, [o.text for o in outcome.expectations if not o.passed]


def test_run_writes_files_and_a_readable_log(tmp_path):
    outcome = run_scenario(SCENARIOS / "uncontrolled_wind.yaml", tmp_path)
    assert {p.name for p in tmp_path.iterdir()} >= {"run.mcap", "kpis.json", "timing.json"}
    log = read_mcap(tmp_path / "run.mcap")
    assert {"/plant", "/controller", STATUS_TOPIC} <= set(log)
    assert len(log["/plant"]) == 201 and len(log["/plant"][0]["q"]) == 7
    assert log[STATUS_TOPIC] == [{"status": "ok", "error": None, "t": 2.0}]
    np.testing.assert_allclose([m["q"][5] for m in log["/plant"]], outcome.result["plant.q[6]"])
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["macro_steps"] == 2000 and timing["us_per_macro_step"] > 0
    n_fmus = len(plugins.default_system().default_block_names())  # our FMUs in the default system
    assert timing["fmu_steps"] == 2000 * n_fmus
    # + the controller at 2 ms and the wind disturbance source at 1 ms
    assert timing["block_steps"] == 2000 * n_fmus + 1000 + 2000
    kpis = json.loads((tmp_path / "kpis.json").read_text())
    assert set(kpis["response_time_s"]) == {f"q{i}" for i in range(1, 8)}


def test_same_scenario_gives_identical_kpis_and_values(tmp_path):
    """Same scenario and run id: the same bytes; another run id changes only the id."""
    a = run_scenario(SCENARIOS / "uncontrolled_wind.yaml", tmp_path / "a", run_id="same")
    b = run_scenario(SCENARIOS / "uncontrolled_wind.yaml", tmp_path / "b", run_id="same")
    c = run_scenario(SCENARIOS / "uncontrolled_wind.yaml", tmp_path / "c")
    for name in ("kpis.json", "run.mcap"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    np.testing.assert_array_equal(a.result.values, b.result.values)
    kc = json.loads((tmp_path / "c" / "kpis.json").read_text())
    assert kc.pop("run_id") == c.run_id != "same"
    ka = json.loads((tmp_path / "a" / "kpis.json").read_text())
    assert ka.pop("run_id") == "same" and ka == kc


BASE = "name: t\nsimulation: {duration: 0.2, step: 0.001}\ncontroller: {name: none}\n"


def test_nan_mid_run_is_named_and_the_log_is_finalized(tmp_path, tiny_fmu):
    sc = _write(
        tmp_path,
        BASE + f"system:\n  blocks:\n    tiny: {{fmu: {tiny_fmu}, step: 0.01, parameters: {{nan_at: 0.05}}}}\n",
    )
    with pytest.raises(errors.NumericalError, match=r"t = 0.05 s: block 'tiny' output 'x\[1\]'") as info:
        run_scenario(sc, tmp_path / "out")
    assert info.value.outcome.kpis["status"] == "error"
    log = read_mcap(tmp_path / "out" / "run.mcap")
    assert log[STATUS_TOPIC][0]["status"] == "error" and "x[1]" in log[STATUS_TOPIC][0]["error"]
    assert len(log["/plant"]) == 5  # t = 0, 0.01 ... 0.04 logged before the failure
    assert json.loads((tmp_path / "out" / "kpis.json").read_text())["status"] == "error"


def test_fmu_error_status_mid_run(tmp_path, tiny_fmu):
    sc = _write(
        tmp_path,
        BASE + f"system:\n  blocks:\n    tiny: {{fmu: {tiny_fmu}, step: 0.01, parameters: {{fail_at: 0.1}}}}\n",
    )
    with pytest.raises(errors.StepError, match="failing on purpose"):
        run_scenario(sc, tmp_path / "out")
    assert read_mcap(tmp_path / "out" / "run.mcap")[STATUS_TOPIC][0]["status"] == "error"


def test_ctrl_c_leaves_a_readable_partial_log(tmp_path):
    @register_controller("test-interrupt")
    def _interrupting(name, step, gains, nominal):
        def law(t, u):
            if t >= 0.05:
                raise KeyboardInterrupt
            return {"F_x": 0.0}

        return FunctionBlock(name, step, {"q": 7}, {"F_x": 1, "F_y": 1, "tau_z": 1}, law)

    sc = _write(tmp_path, BASE.replace("name: none", "name: test-interrupt"))
    with pytest.raises(KeyboardInterrupt):
        run_scenario(sc, tmp_path / "out")
    log = read_mcap(tmp_path / "out" / "run.mcap")
    assert log[STATUS_TOPIC][0]["status"] == "interrupted"
    assert json.loads((tmp_path / "out" / "kpis.json").read_text())["status"] == "interrupted"


def test_vendor_swap_lists_every_missing_port(tmp_path, tiny_fmu):
    sc = _write(tmp_path, BASE + f"system:\n  blocks:\n    plant: {{fmu: {tiny_fmu}, mapping: {{F_x: v}}}}\n")
    with pytest.raises(errors.ScenarioError) as info:
        run_scenario(sc, tmp_path / "out")
    text = str(info.value)
    assert "'F_y': the FMU has no such variable" in text and "'tau_z'" in text
    assert "causality" not in text.split("F_x")[0]  # F_x maps onto the input v: fine
    assert not (tmp_path / "out").exists()


def test_vendor_swap_with_mapping_runs(tmp_path, tiny_fmu):
    # a vendor "integrator" stands in for an extra block fed by the plant through a mapping with a scale
    sc = _write(
        tmp_path,
        BASE + "system:\n  blocks:\n"
        f"    vendor: {{fmu: {tiny_fmu}, step: 0.01, mapping: {{'q6': {{variable: 'u[1]', scale: 2.0}}}}}}\n"
        "  connections:\n    - {from: 'plant.q[6]', to: vendor.q6}\n",
    )
    out = run_scenario(sc, tmp_path / "out")
    assert out.result.status == "ok" and "vendor.x[1]" in out.result


def test_missing_fmu_file_and_unknown_controller_together(tmp_path):
    sc = _write(
        tmp_path,
        "name: t\nsimulation: {duration: 0.1}\ncontroller: {name: nobody}\n"
        "system:\n  blocks:\n    crane: {fmu: nowhere/crane.fmu}\n",
    )
    problems = validate_scenarios([sc])[str(sc)]
    assert any("unknown controller 'nobody'" in p for p in problems)
    assert any("crane.fmu: no such file" in p and "key 'system.blocks.crane.fmu'" in p for p in problems)


def test_cli_validate_lists_all_and_exits_nonzero(tmp_path, capsys):
    good = SCENARIOS / "uncontrolled_wind.yaml"
    bad = _write(tmp_path, "name: x\nsimulation: {duration: -1, speed: 2}\n")
    assert cli.main(["validate", str(good), str(bad)]) == 1
    out = capsys.readouterr().out
    assert f"{good}: ok" in out and "2 problems" in out and "unknown key" in out


def test_cli_run_and_inspect(tmp_path, capsys, tiny_fmu):
    assert cli.main(["run", str(SCENARIOS / "uncontrolled_wind.yaml"), "--out", str(tmp_path)]) == 0
    assert "us per macro step" in capsys.readouterr().out
    assert cli.main(["inspect", str(tiny_fmu)]) == 0
    assert "u[1]" in capsys.readouterr().out


def test_cli_user_error_has_no_traceback(tmp_path, capsys):
    bad = _write(tmp_path, "name: x\nsimulation: {duration: 1}\ncontroller: {name: nobody}\n")
    assert cli.main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown controller 'nobody'" in err and "Traceback" not in err


def _have(*dists):
    from importlib import metadata

    for d in dists:
        try:
            metadata.distribution(d)
        except metadata.PackageNotFoundError:
            return False
    return True


@pytest.mark.skipif(
    not _have("py-crane", "pythonfmu", "component-model", "pint"),
    reason="optional extra: pip install py-crane (with pythonfmu, component-model, pint)",
)
def test_vendor_crane_fmu_moves_the_suspension_point(tmp_path):
    outcome = run_scenario(SCENARIOS / "crane_slew.yaml", tmp_path)
    assert outcome.ok, [o.text for o in outcome.expectations]
    # our FMUs at 1 kHz, the crane at 100 Hz
    assert outcome.result.timing.fmu_steps == 1500 * len(plugins.default_system().default_block_names()) + 150


@pytest.mark.skipif(not _have("py-crane"), reason="optional extra: pip install py-crane")
def test_vendor_crane_needs_execution_tool_is_reported(tmp_path):
    sc = _write(
        tmp_path,
        "name: t\nsimulation: {duration: 0.1}\nsystem:\n  blocks:\n"
        "    crane: {fmu: 'dist:py-crane/examples/MobileCrane.fmu', step: 0.01}\n",
    )
    problems = validate_scenarios([sc])[str(sc)]
    assert any("needsExecutionTool" in p for p in problems)


def test_validate_finds_a_parameter_the_fmu_refuses(tmp_path, fmus):
    """validate initializes each FMU with the scenario's values: the plant's own check of m_load
    (> 0) is found before a run, naming the variable; the same scenario with m_load 14 is ok."""
    bad = _write(tmp_path, "name: t\nsimulation: {duration: 0.1}\nparameters: {plant.m_load: -1}\n")
    problems = validate_scenarios([bad])[str(bad)]
    assert len(problems) == 1 and "block 'plant'" in problems[0]
    assert "m_load = -1 must be greater than 0" in problems[0]
    (tmp_path / "good").mkdir()
    good = _write(tmp_path / "good", "name: t\nsimulation: {duration: 0.1}\nparameters: {plant.m_load: 14}\n")
    assert validate_scenarios([good])[str(good)] == []


def test_missing_optional_package_is_named(tmp_path):
    sc = _write(tmp_path, "name: t\nsimulation: {duration: 0.1}\nrequires: [no-such-dist-xyz]\n")
    problems = validate_scenarios([sc])[str(sc)]
    assert any("pip install no-such-dist-xyz" in p for p in problems)


def test_logging_blocks_selects_channels(tmp_path):
    sc = _write(tmp_path, BASE + "logging: {rate: 50, blocks: [controller]}\n")
    run_scenario(sc, tmp_path / "out")
    log = read_mcap(tmp_path / "out" / "run.mcap")
    assert "/controller" in log and "/plant" not in log and len(log["/controller"]) == 11


@pytest.mark.slow
def test_sigint_during_a_cli_run_leaves_readable_files(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    sc = _write(tmp_path, "name: long\nsimulation: {duration: 600.0, step: 0.001}\ncontroller: {name: none}\n")
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[3]))
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim.run.cli", "run", str(sc), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 60
    while not (out / "run.mcap.partial").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    log = read_mcap(out / "run.mcap")
    assert log[STATUS_TOPIC][0]["status"] == "interrupted" and len(log["/plant"]) > 10
    assert json.loads((out / "kpis.json").read_text())["status"] == "interrupted"


def test_boolean_ports_are_written_and_read(tmp_path, fmus):
    """motor_ok (Boolean input, set by events) and span_lost (Boolean output) cross the master:
    losing motors 1 and 2 at 0.05 s sets the actuator's span_lost from then on."""
    sc = tmp_path / "bool.yaml"
    sc.write_text(
        "name: bool\n"
        "simulation: {duration: 0.1, step: 0.001}\n"
        "controller: {name: none}\n"
        "events:\n"
        "  - {at: 0.05, set: {'actuator.motor_ok[1]': 0, 'actuator.motor_ok[2]': 0}}\n"
        "logging: {rate: 1000}\n"
    )
    outcome = run_scenario(sc, tmp_path / "out")
    lost = outcome.result["actuator.span_lost"]
    t = outcome.result.time
    assert np.all(lost[t < 0.05] == 0.0) and np.all(lost[t > 0.0505] == 1.0)


@pytest.mark.slow
def test_default_run_is_scenario_2_with_the_composite_controller(tmp_path):
    """`slungload run` without a scenario: the README's main job."""
    assert cli.main(["run", "--out", str(tmp_path), "--no-plots"]) == 0
    kpis = json.loads((tmp_path / "kpis.json").read_text())
    assert kpis["stable"] is True and kpis["max_motor_force_N"] <= 20.0
    log = read_mcap(tmp_path / "run.mcap")
    np.testing.assert_allclose(log["/plant"][0]["q"], [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15])


def test_run_writes_plots(tmp_path):
    outcome = run_scenario(SCENARIOS / "uncontrolled_wind.yaml", tmp_path, plots=True)
    png = outcome.files["plots"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_without_the_actuator_the_controller_drives_the_plant(tmp_path):
    # the default is an ideal actuator: the law's u / saturated inputs stay at their NaN start
    sc = _write(
        tmp_path,
        "name: noact\nsimulation: {duration: 1.0, step: 0.001}\n"
        "system: {remove: [actuator, estimator]}\n"
        "initial_state: {q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]}\n"
        "controller: {name: composite, gains: {preset: sim-fl}}\nlogging: {rate: 50}\n",
    )
    out = run_scenario(sc, tmp_path / "out")
    assert out.result.status == "ok" and out.kpis["status"] == "ok"
    assert np.isnan(out.result["controller.u"]).all() and np.isnan(out.result["controller.saturated"]).all()
    assert abs(out.result["controller.F_x"][0]) > 100.0  # the paper's gains, unlimited: no 20 N motors
    assert "actuator.F_motor" not in out.result and out.kpis["max_motor_force_N"] is None


@pytest.mark.slow
def test_an_estimator_outside_the_loop_that_fails_is_recorded_and_the_run_goes_on(tmp_path):
    # crane_osc_controlled without its `remove: [estimator]`: the EKF leaves its model's range
    text = (SCENARIOS / "crane_osc_controlled.yaml").read_text().replace("  remove: [estimator]\n", "")
    text = text.split("\nexpect:")[0] + "\n"
    out = run_scenario(_write(tmp_path, text), tmp_path / "out")
    assert out.result.status == "ok" and out.result.time[-1] == pytest.approx(30.0)
    kpis = json.loads((tmp_path / "out" / "kpis.json").read_text())
    [failed] = kpis["failed_blocks"]
    assert failed["block"] == "estimator" and 0.0 < failed["time"] < 30.0
    log = read_mcap(tmp_path / "out" / "run.mcap")[STATUS_TOPIC]
    assert log[0] == {"status": "block_failed", "block": "estimator", "error": failed["error"], "t": failed["time"]}
    assert log[-1]["status"] == "ok"
    q_hat = out.result["estimator.q_hat[1]"]
    after = out.result.time > failed["time"] + 1e-9
    assert np.isnan(q_hat[after]).all() and np.isfinite(out.result["plant.q"]).all()


@pytest.mark.parametrize("feedback, observers", [("true_state", {"estimator"}), ("estimator", set())])
def test_the_estimator_is_an_observer_only_out_of_the_loop(tmp_path, feedback, observers):
    from cosim.scenario.assemble import assemble

    sc = _write(
        tmp_path,
        f"name: o\nsimulation: {{duration: 0.01}}\nsystem: {{feedback: {feedback}}}\ncontroller: {{name: composite}}\n",
    )
    assert assemble(load_scenario(sc)).master.observers == observers


def test_recover_with_logging_off_reports_how_far_the_run_got(tmp_path):
    """Logging rate 0: the log holds only the KPIs' rows (/cosim/full_rate). After a SIGKILL,
    recover rebuilds kpis.json from them, so the Recovery, the recovered status and timing.json
    must say how far the run got (t = 0.39 s, 39 macro steps of 0.01 s), not 'nothing', 0 s."""
    p = tmp_path / "run.mcap.partial"
    meta = {"name": "s", "step": "0.01", "duration": "1.0", "t0": "0.0", "run_id": "r1"}
    log = McapLogger(p, ["plant.x"], flush_every_s=0.1, metadata=meta)
    sink = log.full_rate_sink(["plant.x"])
    for c in range(4):
        t = 0.01 * np.arange(10 * c, 10 * c + 10)
        sink(t, 2.0 * t[:, None], None)
    killed = p.read_bytes()  # every chunk flushed (the sink's timed flushes); the end not written
    log.close()
    p.write_bytes(killed)
    rec = recover_run(tmp_path)
    _, result = result_from_log(tmp_path / "run.mcap")
    last = float(result.full_rate.record.time[-1])
    assert last == 0.01 * 39  # the log does hold the rows up to the kill
    assert rec.last_t == last
    assert result.status == "incomplete"
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["simulated_s"] == last
    assert timing["macro_steps"] == 39


_LOGGING_OFF = """name: pyonly
simulation: {duration: 20.0, step: 0.001}
controller: {name: none}
system:
  remove: [plant, estimator, actuator]
  blocks:
    gain: {python: gain, options: {size: 1, gain: 2.0}}
logging: {rate: 0}
"""


def test_a_signal_during_a_tap_flush_ends_a_run_without_logging(tmp_path, monkeypatch):
    """A signal inside a tap's flush (a protected call) waits in ``pending`` and is raised as soon
    as the flush returns, whatever is logged: with logging rate 0 (no logged instant to raise it
    after) the run ends within a chunk of 512 steps of it, not at its end (20 000 steps here)."""
    take = FullRateRecorder._take
    sent = []

    def take_and_signal(self, t, rows):
        if not sent:
            sent.append(float(t[-1]))
            os.kill(os.getpid(), signal.SIGTERM)  # delivered in this frame: under Tap.flush
        take(self, t, rows)

    monkeypatch.setattr(FullRateRecorder, "_take", take_and_signal)
    scenario = tmp_path / "s.yaml"
    scenario.write_text(_LOGGING_OFF)
    with pytest.raises(errors.Interrupted) as info:
        run_scenario(scenario, tmp_path / "out")
    outcome = info.value.outcome
    assert sent == [pytest.approx(0.511, abs=1e-12)]  # the first chunk's flush
    assert outcome.kpis["status"] == "interrupted"
    assert outcome.result.timing.macro_steps <= 2 * 512
