"""The engine without the application, and the application's built-ins found through entry points."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cosim import errors, plugins
from cosim.run.runner import run_scenario

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def no_application(monkeypatch):
    """The engine as installed without any application: every entry-point group is empty."""
    monkeypatch.setattr(plugins, "entry_points", lambda group: {})
    plugins.load_one.cache_clear()
    yield
    plugins.load_one.cache_clear()


def test_a_fresh_process_finds_the_built_ins_without_any_set_up_call():
    code = (
        "from cosim.scenario.registry import controller_names; from cosim.observe.kpi import kpi_names; "
        "from cosim.scenario.signals import block_types; from cosim import plugins; "
        "print(controller_names(), kpi_names(), block_types(), plugins.default_system().__name__, "
        "sorted(plugins.load('slungload.commands')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == (
        "['composite', 'lqr', 'none', 'osc', 'superposition'] ['slungload'] "
        "['gain', 'second_derivative', 'shuttle'] slungload.defaults ['analyze', 'build', 'export-controller', 'report']"
    )


def test_a_vendor_system_runs_on_the_engine_alone(no_application, tmp_path, tiny_fmu):
    sc = tmp_path / "v.yaml"
    sc.write_text(
        "name: vendor\nsimulation: {duration: 0.1, step: 0.01}\n"
        f"system:\n  blocks:\n    tiny: {{fmu: {tiny_fmu}, step: 0.01, parameters: {{k: 2.0}}}}\n"
        "events:\n  - {at: 0.0, set: {'tiny.u[1]': 1.0}}\n"
    )
    out = run_scenario(sc, tmp_path / "out")
    k = json.loads((tmp_path / "out" / "kpis.json").read_text())
    assert list(out.result.names[:1]) and all(n.startswith("tiny.") for n in out.result.names)
    assert k["status"] == "ok" and "stable" not in k and sorted(k["signals"]) == ["tiny.x[1]", "tiny.x[2]", "tiny.y"]


def test_without_the_application_its_scenario_keys_are_clear_errors(no_application, tmp_path):
    sc = tmp_path / "c.yaml"
    sc.write_text(
        "name: crane\nsimulation: {duration: 0.1}\ninitial_state: {q: [0, 0, 0, 0, 0, 0, 0.1]}\n"
        "controller: {name: composite}\n"
        "disturbances: [{body: platform, profile: constant, value: [1, 0, 0]}]\n"
    )
    with pytest.raises(errors.ScenarioError) as exc:
        run_scenario(sc, tmp_path / "out")
    text = "\n".join(exc.value.problems)
    assert "the default system takes no 'initial_state.q'" in text
    assert "unknown controller 'composite'" in text
    assert "the default system names no body 'platform'" in text
    with pytest.raises(errors.ScenarioError, match="no default scenario"):
        plugins.default_scenario()


def test_a_broken_entry_point_names_itself(monkeypatch):
    from importlib import metadata

    ep = metadata.EntryPoint("broken", "no_such_module_xyz:thing", "slungload.kpis")
    monkeypatch.setattr(plugins, "entry_points", lambda group: {"broken": ep} if group == "slungload.kpis" else {})
    plugins.load_one.cache_clear()
    try:
        with pytest.raises(
            errors.CosimError,
            match="entry point 'broken' of group 'slungload.kpis' "
            r"\(no_such_module_xyz:thing\) cannot be loaded",
        ):
            plugins.load("slungload.kpis")
    finally:
        plugins.load_one.cache_clear()
