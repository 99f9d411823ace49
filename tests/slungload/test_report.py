"""The study report: our KPIs beside the paper's, every study listed, facts computed from runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from slungload.report import write_report

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture
def studies(tmp_path):
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for name in ("table2_s1_ca", "table3_s1_omni"):
        text = (SCENARIOS / f"{name}.yaml").read_text().replace("duration: 20.0", "duration: 1.0")
        text = text.split("\nexpect:")[0] + "\npaper:" + text.split("\npaper:")[1]
        (folder / f"{name}.yaml").write_text(text)
    return folder


def test_report_puts_our_numbers_beside_the_papers(tmp_path, studies, fmus):
    report = write_report(studies, tmp_path / "rep", analysis=False).read_text()
    assert "## Table II" in report and "## Table III" in report and "## Every study" in report
    row = next(line for line in report.splitlines() if line.startswith("| S1 (CA) |"))
    assert " / 7.44 |" in row and " / 21870 |" in row          # the paper's column
    assert " / +17.19% |" in report                             # the paper's omni energy ratio (paper.values)
    assert "The command at t = 0 is far beyond the motors" in report
    assert "## Studies expected and not found (34 of 36)" in report and "- `fig16_50kg_20N`" in report
    assert (tmp_path / "rep" / "figures" / "table2_s1_ca.png").stat().st_size > 10_000


@pytest.mark.slow
def test_report_includes_the_linear_analysis(tmp_path, studies, fmus):
    report = write_report(studies, tmp_path / "rep", only="table2").read_text()
    assert "## Linear analysis of the default system" in report
    assert "largest stable load composite" in report


def test_the_fl_gap_is_stated_with_computed_numbers():
    import math

    import numpy as np

    from controllers import build_controller
    from cosim.master import Result
    from cosim.run import RunOutcome
    from cosim.scenario import load_scenario
    from slungload.analysis.closed_loop import rest_loop
    from slungload.report import Study, _Context, _fl_gap

    ours = {"table2_s1_ca": (11.6, 11.6, 0.037, 0.056), "table2_s1_sa": (11.6, 11.6, 0.037, 0.056),
            "table2_s2_ca": (13.2, 13.1, 0.050, 0.059), "table2_s2_sa": (14.1, 13.1, 0.050, 0.059),
            "table2_s2_ca_pd": (11.5, 11.4, 0.069, 0.081), "table2_s2_sa_pd": (11.5, 11.4, 0.068, 0.082)}
    by = {}
    for name, (t6, t7, p6, p7) in ours.items():
        kpis = {"response_time_s": {"q6": t6, "q7": t7}, "peak_rad": {"q6": p6, "q7": p7},
                "stability_fit": {"rate_1_s": -0.3367}}
        empty = Result(["plant.q[6]"], np.empty(0), np.empty((0, 1)))
        by[name] = Study(load_scenario(SCENARIOS / f"{name}.yaml"), RunOutcome(empty, kpis))
    ctx = _Context(by)
    text = "\n".join(_fl_gap(list(by.values()), ctx))
    assert not ctx.problems
    pole = rest_loop({}, build_controller("sim-fl"), 1e-3).max_real
    assert "Ours 11.6-14.1 s for the FL rows of Table II against the paper's 7.4-11.4 s" in text
    assert f"Re {pole:.3f} to" in text and f"= {math.log(100) / -pole:.1f} to" in text
    assert "= 13.7 to 13.9 s" in text             # ln(100) / 0.337 (CA), / 0.332 (SA)
    assert "|Re| of 0.40 to 0.62 1/s" in text     # what the paper's 7.4-11.4 s would need
    assert "S2 0.47-0.69; S1 0.79-1.30" in text
    assert "The KPI definition does not explain the gap" in text
    assert "match the paper within 1% to 12%" in text   # the PD rows
    assert "ordering of the peaks is reversed" in text
    assert "unexplained by anything the paper gives" in text


def _folder(tmp_path, files: dict[str, str]) -> Path:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for name, text in files.items():
        (folder / f"{name}.yaml").write_text(text)
    return folder


_STUDY = "name: {name}\nsimulation: {{duration: 0.2, step: 0.001}}\nlogging: {{rate: 50}}\n"


def test_a_study_of_the_manifest_that_is_missing_is_listed(tmp_path, fmus):
    from slungload.paper import load_manifest
    from slungload.report import render_report, run_studies

    manifest = tmp_path / "manifest.yaml"
    manifest.write_text("figures: [{figure: Fig 9, title: wind}]\nstudies: [wind_a, wind_b, wind_c]\n")
    paper = ("paper:\n  figure: Fig 9\n  source: V.E\n  claim: the wrench settles\n"
             "  show: {{t: {{kpi: status}}}}\n  finding: 'status {{t}}'\n")
    folder = _folder(tmp_path, {"wind_b": _STUDY.format(name="wind_b") + paper.format(),
                                "wind_c": _STUDY.format(name="wind_c")})
    studies = run_studies(folder, tmp_path / "out")
    report = render_report(studies, manifest=load_manifest(manifest))
    assert "## Studies expected and not found (1 of 3)\n\nThe manifest `manifest.yaml`" in report
    assert ":\n\n- `wind_a`\n\n## Studies expected without a `paper:` section" in report
    assert "no figure shows them:\n\n- `wind_c`\n\n## Fig 9" in report
    assert "## Fig 9: wind" in report
    assert "**[wind_b](figures/wind_b.png)** (V.E). Paper: the wrench settles. Ours: status ok" in report


@pytest.mark.parametrize("paper, problem", [
    ("  source: V.E\n", "key 'paper': 'figure' is required"),
    ("  figure: Fig 9\n  source: V.E\n  colour: red\n", "key 'paper.colour': unknown key (expected one of: "),
    ("  figure: Fig 9\n  source: V.E\n  show: {a: {kpi: x, signal: plant.q}}\n",
     "key 'paper.show.a': give exactly one of: kpi, signal, linear, measure, param"),
    ("  figure: Fig 9\n  source: V.E\n  show: {a: {linear: poles}}\n",
     "key 'paper.show.a.linear': expected one of max_real, frequency, fastest, max_z, min_stable_gain, got 'poles'"),
    ("  figure: Fig 9\n  source: V.E\n  values: {a: fast}\n", "key 'paper.values.a': expected number, got str"),
    ("  figure: Fig 9\n  source: V.E\n  show: {a: {kpi: x}}\n  finding: 'ours {b}'\n",
     "key 'paper.finding': '{b}' is not a quantity of paper.show (it has: a)"),
])
def test_a_malformed_paper_section_is_a_clear_error_before_any_run(tmp_path, paper, problem):
    from cosim.errors import ScenarioError
    from slungload.report import run_studies

    folder = _folder(tmp_path, {"bad": _STUDY.format(name="bad") + "paper:\n" + paper,
                                "good": _STUDY.format(name="good")})
    with pytest.raises(ScenarioError) as info:
        run_studies(folder, tmp_path / "out")
    message = str(info.value)
    assert f"{folder / 'bad.yaml'}:" in message and problem in message, message
    assert not (tmp_path / "out").exists()      # nothing ran


def test_a_quantity_that_cannot_be_computed_is_listed_with_its_reason(tmp_path, fmus):
    from slungload.report import render_report, run_studies

    paper = ("paper:\n  figure: Fig 9\n  source: V.E\n"
             "  show: {late: {signal: 'plant.q[5]', after: 10}, pole: {linear: max_real}}\n"
             "  finding: '{late} {pole}'\n")
    studies = run_studies(_folder(tmp_path, {"short": _STUDY.format(name="short") + paper}), tmp_path / "out")
    report = render_report(studies)
    assert "Ours: – –" in report
    assert "## Quantities not computed" in report
    assert "- `short`: paper.show.late: signal 'plant.q[5]' not recorded in that window" in report
    assert "- `short`: linear analysis at rest: ScenarioError: " in report and "no controller to linearize" in report


def test_every_study_of_the_manifest_is_a_scenario_of_its_figure():
    from cosim.scenario import load_scenario
    from slungload.paper import load_manifest
    from slungload.report import ANALYSES

    manifest = load_manifest(analyses=tuple(ANALYSES))
    figures = {f.figure for f in manifest.figures}
    for name in manifest.studies:
        paper = load_scenario(SCENARIOS / f"{name}.yaml").data["paper"]
        assert paper["figure"] in figures, name
