"""The stability limit of a sweep by linear analysis (slungload/stability_limit.py, entry point
``linear`` of ``cosim.limits``): a bisection over the load mass on our plant, and its linear limit
from the closed loop's eigenvalues."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from controllers import build_controller
from cosim.sweep import run_sweep
from slungload.analysis.sweeps import closed_loop_sweep
from tests.cosim.sweep.conftest import BASE
from tests.cosim.sweep.test_campaign import _kpi_table


@pytest.mark.slow
def test_bisection_brackets_the_largest_stable_load_and_the_linear_limit_agrees(tmp_path):
    # 20 s runs: the stability KPI fits the decay of the error's envelope over the second half of
    # the run, and the slow swing (2.36 rad/s, 2.7 s period) needs that long to show its trend;
    # 2 or 8 s runs of 1.4 kg are 'undecided' (and a bisection treats undecided as not stable)
    (tmp_path / "short.yaml").write_text(BASE)
    path = tmp_path / "sweep.yaml"
    path.write_text("""\
name: bisect
base: short.yaml
set: {simulation.duration: 20.0}
bisect: {key: plant.m_load, low: 1.4, high: 40.0, tol: 8.0, linear: true}
""")
    df = run_sweep(path, tmp_path / "out", workers=2)
    (b,) = json.loads((tmp_path / "out" / "bisect.json").read_text())
    assert b["runs"] == len(df) == 5  # both ends, then 38.6 -> 19.3 -> 9.65 -> 4.83 kg
    assert list(df["plant.m_load"][:2]) == [1.4, 40.0]
    lo, hi = b["largest_stable"], b["first_unstable"]
    assert 0 < hi - lo <= 8.0
    cls = {m: bool(st) for m, st in zip(df["plant.m_load"], df["stable"])}
    assert cls[lo] and not cls[hi]
    assert all(cls[m] for m in cls if m <= lo) and not any(cls[m] for m in cls if m >= hi)
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert f"largest stable {lo:.6g}, first unstable {hi:.6g} (5 runs)" in summary
    lin = closed_loop_sweep(build_controller("sim-fl"), "m_load", list(np.geomspace(1.4, 40.0, 25)))["largest_stable"]
    assert b["linear"]["limit"] == lin["limit"] and b["linear"]["stable_to_end"] == lin["stable_to_end"]
    assert "Linear analysis (eigenvalues at rest): largest stable" in summary
    again = run_sweep(path, tmp_path / "out", workers=1, resume=True, plots=False)  # resumed: nothing runs
    assert len((tmp_path / "out" / "journal.jsonl").read_text().splitlines()) == 5
    pd.testing.assert_frame_equal(_kpi_table(again), _kpi_table(df), check_exact=True)
