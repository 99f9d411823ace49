"""The study report: our KPIs beside the paper's, every study listed, facts computed from runs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cosim.report import write_report

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture
def studies(tmp_path):
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for name in ("table2_s1_ca", "table3_s1_omni"):
        text = (SCENARIOS / f"{name}.yaml").read_text().replace("duration: 20.0", "duration: 1.0")
        text = text.split("expect:")[0] + "paper:" + text.split("paper:")[1]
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
