"""review2: defects found in the report driven by the scenarios' ``paper:`` sections; each test
fails while the defect is there (the lead decides the fix)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim import errors
from cosim.master import Result
from cosim.run import RunOutcome
from cosim.scenario import parse_scenario

_STUDY = "name: {name}\nsimulation: {{duration: 0.2, step: 0.001}}\nlogging: {{rate: 50}}\n"


def _study(name: str, paper: str, kpis: dict):
    from slungload.report import Study

    sc = parse_scenario(_STUDY.format(name=name) + "paper:\n" + paper, f"{name}.yaml")
    return Study(sc, RunOutcome(Result(["plant.q[6]"], np.empty(0), np.empty((0, 1))), kpis))


@pytest.mark.parametrize("paper", [
    "  figure: Fig 9\n  source: V.E\n  show: {e: {kpi: energy_metric}}\n  finding: 'ours {e:.2f}'\n",
    "  figure: Fig 9\n  source: V.E\n  show: {e: {kpi: energy_metric}}\n  claim: 'paper {e:.1%}'\n",
    "  figure: Fig 9\n  source: V.E\n  show: {e: {kpi: energy_metric, format: 'zz'}}\n  finding: 'ours {e}'\n",
    "  figure: Table II\n  source: T2\n  kpis: {response_time_s: {q6: '7.44', q7: 9.6}}\n",
], ids=["format-spec-in-finding", "format-spec-in-claim", "bad-format", "paper-kpi-not-a-number"])
def test_review2_a_text_the_report_cannot_format_is_refused_before_any_run(tmp_path: Path, paper: str):
    """REVIEW2 DEFECT (crash after every run): paper_problems (slungload/paper.py) checks only the
    field names of claim/finding, and the schema takes any string as ``format``; a format spec in
    the prose (``{e:.2f}``: the value is already a string) or a bad ``format`` passes
    load_studies, and render_report raises ValueError once every study has run (write_report
    runs them all first). So does a paper.kpis value that is not a number (the schema types
    paper.kpis as any object): TypeError in the Table II analyses."""
    from slungload.report import load_studies, render_report

    folder = tmp_path / "scenarios"
    folder.mkdir()
    (folder / "bad.yaml").write_text(_STUDY.format(name="bad") + "paper:\n" + paper)
    try:
        load_studies(folder)
    except errors.ScenarioError as exc:   # the fix: refused before anything runs, naming the file and key
        assert f"{folder / 'bad.yaml'}:" in str(exc) and "paper." in str(exc)
        return
    render_report([_study("bad", paper, {"energy_metric": 31560.0,
                                         "response_time_s": {"q6": 8.0, "q7": 9.0}})])   # accepted: it must render


def test_review2_a_kpi_missing_from_kpis_json_is_listed_as_not_computed():
    """REVIEW2 DEFECT (misleading): a ``kpi:`` (or ``param:``, ``measure:``) quantity that the run
    does not have (a typo: ``energy_metrik``) prints '–' and is not listed under "Quantities not
    computed"; only signals, linear analyses and missing studies are (report.py _Context._raw)."""
    from slungload.report import render_report

    st = _study("wind", "  figure: Fig 9\n  source: V.E\n  show: {e: {kpi: energy_metrik}}\n"
                        "  finding: 'ours {e}'\n", {"energy_metric": 31560.0})
    report = render_report([st])
    assert "Ours: ours –" in report                         # what it prints
    assert "## Quantities not computed" in report and "energy_metrik" in report.split("## Quantities not computed")[1]


def test_review2_every_number_of_paper_kpis_is_in_the_report():
    """REVIEW2 DEFECT (dropped silently): ``paper.kpis`` is shown only where a column of the
    study's figure names the same key; a key no column names (here ``settling_s`` of a Table II
    study), or any paper.kpis of a figure without columns (Fig 9), is not in the report and no
    problem says so."""
    from slungload.report import render_report

    table2 = _study("table2_x", "  figure: Table II\n  source: Table II, S9\n  row: S9\n"
                                "  kpis: {energy_metric: 31560, settling_s: 4.25}\n", {"energy_metric": 30000.0})
    fig9 = _study("fig9_x", "  figure: Fig 9\n  source: V.E\n  kpis: {peak_rad: {q6: 0.0625}}\n",
                  {"peak_rad": {"q6": 0.05}})
    report = render_report([table2, fig9])
    assert " / 31560 |" in report                           # the column that exists
    assert "4.25" in report and "0.0625" in report


def test_review2_a_relative_quantity_of_zero_is_minus_one():
    """REVIEW2 DEFECT (minor, wrong result): ``relative_to`` gives ours / theirs - 1 only when
    ours is truthy (report.py _Context.quantity: ``if value and base``): ours = 0 against
    theirs = 5 gives None ('–', and nothing listed) instead of -1."""
    from slungload.report import _Context

    a = _study("a", "  figure: Fig 9\n  source: V.E\n", {"max_motor_force_N": 0.0})
    b = _study("b", "  figure: Fig 9\n  source: V.E\n", {"max_motor_force_N": 5.0})
    ctx = _Context({"a": a, "b": b})
    assert ctx.quantity({"kpi": "max_motor_force_N", "relative_to": "b"}, a, "x") == -1.0
    assert ctx.quantity({"kpi": "max_motor_force_N", "relative_to": "a"}, b, "x") is None   # 5 / 0: none


def test_review2_two_studies_of_one_name_are_refused_before_any_run(tmp_path: Path):
    """REVIEW2 DEFECT (lost data): load_studies (report.py) takes two files whose scenarios have
    the same ``name:``; run_studies then runs both into ``out/runs/<name>`` (the second's files
    replace the first's), write_report copies both plots to ``figures/<name>.png``, and the
    report's studies by name (_Context.by) keep only the second: the first run is lost."""
    from slungload.report import load_studies

    folder = tmp_path / "scenarios"
    folder.mkdir()
    for stem in ("wind_a", "wind_b"):
        (folder / f"{stem}.yaml").write_text(_STUDY.format(name="wind") + "paper:\n  figure: Fig 9\n  source: V.E\n")
    with pytest.raises(errors.ScenarioError, match="wind"):
        load_studies(folder)


SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_review2_the_fl_gap_analysis_states_no_gap_when_ours_are_the_papers():
    """REVIEW2 DEFECT (misleading: a conclusion written in, not computed): _fl_gap (report.py)
    opens with "the FL gap is not explained", says "The KPI definition does not explain the gap"
    and "The gap is unexplained by anything the paper gives" whatever the numbers: here our
    response times and peaks are the paper's own, and the text still reports a gap."""
    from cosim.scenario import load_scenario
    from slungload.report import Study, _Context, _fl_gap

    by = {}
    for name in ("table2_s1_ca", "table2_s2_ca", "table2_s2_ca_pd"):
        sc = load_scenario(SCENARIOS / f"{name}.yaml")
        kpis = dict(sc.data["paper"]["kpis"])           # ours = the paper's
        by[name] = Study(sc, RunOutcome(Result(["plant.q[6]"], np.empty(0), np.empty((0, 1))), kpis))
    text = "\n".join(_fl_gap(list(by.values()), _Context(by)))
    ours = [by[n].kpis["response_time_s"][j] for n in ("table2_s1_ca", "table2_s2_ca") for j in ("q6", "q7")]
    assert f"Ours {min(ours):.1f}-{max(ours):.1f} s for the FL rows of Table II against the paper's " \
           f"{min(ours):.1f}-{max(ours):.1f} s" in text      # the numbers: no gap
    assert "gap" not in text, text


def test_review2_the_initial_command_analysis_follows_the_command():
    """REVIEW2 DEFECT (misleading: a conclusion written in): _a_initial_command (report.py) says
    "The command at t = 0 is far beyond the motors ... The actuators therefore saturate at the
    start" for any nonzero command; here it is 5 N, well within six 20 N motors."""
    from slungload.report import Study, _a_initial_command, _Context

    sc = parse_scenario(_STUDY.format(name="small") + "paper:\n  figure: Table II\n  source: T2\n"
                        "  kpis: {energy_metric: 1}\n", "small.yaml")
    r = Result(["controller.F_x", "controller.F_y"], np.array([0.0, 0.001]), np.array([[3.0, 4.0], [3.0, 4.0]]))
    st = Study(sc, RunOutcome(r, {}))
    text = "\n".join(_a_initial_command([st], _Context({"small": st})))
    assert "5 to 5 N" in text                               # the number it computed
    assert "far beyond the motors" not in text and "saturate at the start" not in text, text
