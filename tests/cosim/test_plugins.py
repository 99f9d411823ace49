"""The engine without the application, and the application's built-ins found through entry points."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from importlib import metadata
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


def _group(role: str) -> str:
    """The engine's entry-point group for ``role`` (``controllers``, ``kpis``, ...), by its last part."""
    (group,) = [g for g in plugins.GROUPS if g.rpartition(".")[2] == role]
    return group


def _declared(role: str) -> list[str]:
    """The names the installed application declares under the group of ``role`` (its metadata)."""
    return sorted({ep.name for ep in metadata.distribution("slungload").entry_points if ep.group == _group(role)})


def test_the_installed_entry_points_are_those_pyproject_declares():
    """An installation older than pyproject.toml (``pip install -e .`` not rerun) is named here."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    table = {**project.get("entry-points", {}), "console_scripts": project.get("scripts", {})}
    declared = {(group, name, value) for group, entries in table.items() for name, value in entries.items()}
    installed = {(ep.group, ep.name, ep.value) for ep in metadata.distribution("slungload").entry_points}
    assert installed == declared, "the installed entry points differ from pyproject.toml: pip install -e ."
    assert set(project.get("entry-points", {})) <= set(plugins.GROUPS), "a group the engine does not read"


def test_a_fresh_process_finds_the_built_ins_without_any_set_up_call():
    """In a new interpreter, every name the application declares is found, and none of them was
    registered in-process (by a hidden call at import): the registries hold the engine's own only."""
    code = (
        "import json; from cosim import plugins; from cosim.observe import kpi; "
        "from cosim.scenario import registry, signals; "
        "print(json.dumps({'controllers': registry.controller_names(), 'kpis': kpi.kpi_names(), "
        "'blocks': signals.block_types(), 'system': plugins.default_system().__name__, "
        f"'commands': sorted(plugins.load({_group('commands')!r})), "
        "'registered': sorted([*registry._REGISTRY, *kpi._KPIS, *signals._TYPES])}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    found = json.loads(out.stdout)
    engine_own = set(found["registered"])
    declared_names = {name for role in ("controllers", "kpis", "blocks") for name in _declared(role)}
    assert engine_own.isdisjoint(declared_names), "an application built-in registered by a call"
    assert found["controllers"] == _declared("controllers") and found["kpis"] == _declared("kpis")
    assert found["blocks"] == sorted(engine_own | set(_declared("blocks")))
    (system,) = [ep for ep in metadata.distribution("slungload").entry_points if ep.group == _group("system")]
    assert found["system"] == system.module and found["commands"] == _declared("commands")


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
    group = _group("kpis")
    ep = metadata.EntryPoint("broken", "no_such_module_xyz:thing", group)
    monkeypatch.setattr(plugins, "entry_points", lambda g: {"broken": ep} if g == group else {})
    plugins.load_one.cache_clear()
    try:
        with pytest.raises(
            errors.CosimError,
            match=f"entry point 'broken' of group '{re.escape(group)}' "
            r"\(no_such_module_xyz:thing\) cannot be loaded",
        ):
            plugins.load(group)
    finally:
        plugins.load_one.cache_clear()


def test_an_entry_point_under_a_groups_old_name_is_found_and_the_new_name_wins(monkeypatch):
    """0.1.0's ``slungload.*`` groups are still read for one release: an entry declared only there is
    found, one declared under both names is the new group's, and asking by the old name reads both."""

    def ep(name: str, value: str, group: str) -> metadata.EntryPoint:
        return metadata.EntryPoint(name, value, group)

    declared = {
        "cosim.kpis": [ep("both", "new.module:fn", "cosim.kpis")],
        "slungload.kpis": [ep("both", "old.module:fn", "slungload.kpis"), ep("old", "old.module:g", "slungload.kpis")],
    }
    monkeypatch.setattr(plugins.metadata, "entry_points", lambda group: declared.get(group, []))
    found = {n: e.value for n, e in plugins.entry_points("cosim.kpis").items()}
    assert found == {"both": "new.module:fn", "old": "old.module:g"}
    assert {n: e.value for n, e in plugins.entry_points("slungload.kpis").items()} == found
    assert plugins.OLD_GROUPS["cosim.kpis"] == "slungload.kpis" and set(plugins.OLD_GROUPS) == set(plugins.GROUPS)
