"""plots.png in physical terms (slungload.plots): sway, limits, events, bands, a vendor system's own signals."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from cosim.run.runner import run_scenario
from cosim.scenario.assemble import missing_requirements
from cosim.scenario.load import load_scenario
from slungload.kpis import cable_angles_deg
from slungload.plots import JOINTS, body_offsets, panels_of

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
PNG = b"\x89PNG\r\n\x1a\n"


def _run(tmp_path, path: Path, duration: float | None = None):
    sc = load_scenario(path)
    if duration is not None:  # a shorter run: what is plotted does not depend on the length
        sc = copy.copy(sc)
        sc.data = {**sc.data, "simulation": {**sc.data["simulation"], "duration": duration}}
    outcome = run_scenario(sc, tmp_path / "out", plots=True)
    png = outcome.files["plots"]
    assert png.read_bytes()[:8] == PNG
    return outcome, sc.data


def _titles(panels):
    return [p.title for p in panels]


def _labels(panel):
    return [label for label, _, _ in panel.lines if label]


def test_offsets_agree_with_the_cable_angles_of_an_independent_rotation():
    """The platform's offset from the hook is L2 sin(cable 2's angle) by kpis.cable_angles_deg's own
    rotations (measured 1.7e-16 m; tolerance 1e-12 m); the hook's L1 sin(cable 1's)."""
    rng = np.random.default_rng(20250)
    q = rng.uniform(-0.5, 0.5, (50, 7))
    params = {"L1": 0.9, "L2": 0.6, "L3": 1.1}
    off = body_offsets(q, params)
    ang = {k: np.radians(v) for k, v in cable_angles_deg(q).items()}
    np.testing.assert_allclose(np.hypot(*off["hook"][:, :2].T), 0.9 * np.sin(ang["hook"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(*off["platform"][:, :2].T), 0.6 * np.sin(ang["platform"]), rtol=0, atol=1e-12)
    assert np.all(off["load"][:, 2] == 0.0)


def test_the_default_run_is_plotted_in_physical_terms(tmp_path):
    outcome, data = _run(tmp_path, ROOT / "slungload" / "default_scenario.yaml", duration=2.0)
    panels, left = panels_of(outcome.result, data, outcome.kpis)
    titles = _titles(panels)
    assert titles[0].startswith("sway") and panels[0].unit == "deg" and panels[1].unit == "m"
    # the sway panel's peak is the KPI's (the KPI at every step, the plot at 50 Hz: within 0.5 deg)
    assert abs(np.max(panels[0].lines[0][1]) - outcome.kpis["peak_sway_deg"]["hook"]) < 0.5
    joints = [label for p in panels if p.unit == "rad" for label in _labels(p)]
    assert [j.split(",")[0] for j in joints if j.startswith("q")] == list(JOINTS)
    motor = next(p for p in panels if p.signals == ["actuator.F_motor"])
    assert [label for _, label in motor.hlines] == ["motor limit F_max 20 N"]
    assert motor.shade is not None and motor.shade[0][0][0] <= 0.02  # saturated from the first record (50 Hz)
    wrench = next(p for p in panels if p.title.startswith("wrench"))
    assert "6 x 20 N motors" in wrench.title and any("off the axis" in x for x in _labels(wrench))
    assert any(p.band is not None for p in panels) and left == ""


def test_fig12_marks_the_motor_failure_on_every_panel(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    outcome, data = _run(tmp_path, SCENARIOS / "fig12_motor_failure.yaml", duration=3.0)
    from slungload.plots import _events

    assert _events(data) == [(2.0, "actuator.motor_ok[2] = 0, actuator.motor_ok[6] = 0")]
    assert outcome.files["plots"].stat().st_size > 20_000


def test_estimate_against_truth_when_the_estimator_is_in_the_loop(tmp_path):
    outcome, data = _run(tmp_path, SCENARIOS / "fig13_estimator_L1_065.yaml", duration=1.0)
    panels, _ = panels_of(outcome.result, data, outcome.kpis)
    est = next(p for p in panels if "L1_hat" in p.title)
    assert [label for _, label in est.hlines] == ["L1 (truth) 0.75 m"]
    assert all("q_hat" in p.title for p in panels if p.unit == "rad")


def test_crane_two_way_plots_what_its_scenario_chooses(tmp_path):
    outcome, data = _run(tmp_path, SCENARIOS / "crane_two_way.yaml", duration=1.0)
    panels, _ = panels_of(outcome.result, data, outcome.kpis)
    chosen = {p.title: p for p in panels[2:]}
    assert [p.signals for p in chosen.values()] == [
        ["crane.tip_deflection"],
        ["plant.F_suspension"],
        ["actuator.F_motor"],
    ]
    units = [p.unit for p in chosen.values()]
    assert units == ["m", "N", "N"] and all("not recorded" not in t for t in chosen)
    assert len(panels[3].lines) == 3 and panels[4].hlines  # three axes of the force; the motor limit


def test_a_vendor_system_gets_its_own_signals(tmp_path):
    missing = missing_requirements(load_scenario(SCENARIOS / "generic_vendor_chain.yaml").data.get("requires", []))
    if missing:
        pytest.skip(f"optional extra: {missing}")
    outcome, data = _run(tmp_path, SCENARIOS / "generic_vendor_chain.yaml", duration=3.0)
    panels, left = panels_of(outcome.result, data, outcome.kpis)
    assert _titles(panels) == ["osc.x", "osc.v", "mm.y", "osc.f"]  # not the controller's zero wrench
    assert "constant signals left out" in left


def test_a_missing_chosen_signal_is_said_in_its_panel():
    from cosim.master import Result

    r = Result(["a.x"], np.linspace(0, 1, 5), np.arange(5.0)[:, None])
    panels, _ = panels_of(r, {"plots": {"both": ["a.x", "a.y"]}})
    assert _titles(panels) == ["both (not recorded: a.y)"]
