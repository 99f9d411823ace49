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
    assert "+17.19 %" in report                                 # the paper's omni energy ratio
    assert "The command at t = 0 is far beyond the motors" in report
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
    from slungload.report import Study, _fl_gap

    ours = {"table2_s1_ca": (11.6, 11.6, 0.037, 0.056), "table2_s1_sa": (11.6, 11.6, 0.037, 0.056),
            "table2_s2_ca": (13.2, 13.1, 0.050, 0.059), "table2_s2_sa": (14.1, 13.1, 0.050, 0.059),
            "table2_s2_ca_pd": (11.5, 11.4, 0.069, 0.081), "table2_s2_sa_pd": (11.5, 11.4, 0.068, 0.082)}
    by = {}
    for name, (t6, t7, p6, p7) in ours.items():
        kpis = {"response_time_s": {"q6": t6, "q7": t7}, "peak_rad": {"q6": p6, "q7": p7},
                "stability_fit": {"rate_1_s": -0.3367}}
        empty = Result(["plant.q[6]"], np.empty(0), np.empty((0, 1)))
        by[name] = Study(load_scenario(SCENARIOS / f"{name}.yaml"), RunOutcome(empty, kpis))
    text = "\n".join(_fl_gap(by))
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
