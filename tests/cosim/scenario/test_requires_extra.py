"""A scenario's missing ``requires:`` names the optional extra that installs them all, when one does."""

from __future__ import annotations

from cosim.run.runner import validate_scenarios
from cosim.scenario import assemble


def test_extras_providing_reads_the_installed_metadata():
    # slungload's [crane] extra lists these four (pyproject.toml); no extra lists a made-up name
    assert assemble.extras_providing(["py-crane", "pythonfmu", "component_model", "Pint"]) == ["slungload[crane]"]
    assert assemble.extras_providing(["py-crane", "no-such-package-xyz"]) == []


def test_validate_on_a_plain_install_names_the_extra(tmp_path, monkeypatch):
    """Before: 'needs packages that are not installed: ... (pip install ...)', no word of the extra."""
    monkeypatch.setattr(assemble, "missing_requirements", lambda names: list(names))  # a plain install
    sc = tmp_path / "s.yaml"
    sc.write_text("name: s\nrequires: [py-crane, pint]\nsimulation: {duration: 0.01}\ncontroller: {name: none}\n")
    (problem,) = validate_scenarios([sc])[str(sc)]
    assert "needs packages that are not installed: py-crane, pint" in problem
    assert problem.endswith(
        "(pip install py-crane pint, or the extra that has them all: pip install 'slungload[crane]')"
    )
