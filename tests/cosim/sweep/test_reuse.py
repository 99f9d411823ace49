"""Persistent workers: reset FMU instances run bit for bit as fresh ones, the same table, hung cases."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from cosim.fmi.reuse import InstancePool, active_pool, reusing
from cosim.scenario.assemble import assemble
from cosim.scenario.load import Scenario, load_scenario
from cosim.sweep import run_sweep
from cosim.sweep.execute import run_case
from cosim.sweep.spec import load_sweep
from tests.cosim.sweep.conftest import BASE
from tests.cosim.sweep.test_campaign import CRASH, GRID

VOLATILE = ["wall_s", "run_id"]  # the clock, and a fresh id per run


def _record(sc: Scenario, build_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    asm = assemble(sc, build_dir)
    result = asm.master.run(n_steps=asm.n_steps)
    return result.time, result.values


def test_a_reset_instance_runs_bit_for_bit_as_a_fresh_one(tmp_path, build_dir):
    (tmp_path / "short.yaml").write_text(BASE)
    sc = load_scenario(tmp_path / "short.yaml")
    fresh = _record(sc, build_dir)
    pool = InstancePool()
    with reusing(pool):
        first = _record(sc, build_dir)  # fresh instances, given back reset
        again = [_record(sc, build_dir) for _ in range(2)]  # the reset ones
    # every FMU of the default system (plant, actuator, estimator) was reused twice
    assert pool.stats == {"fresh": 3, "reused": 6, "reset_failed": 0}
    for t, v in (first, *again):
        assert np.array_equal(t, fresh[0]) and np.array_equal(v, fresh[1])  # exactly, every signal
    pool.clear()
    assert pool.idle() == 0 and active_pool() is None


def test_a_case_without_files_has_the_record_of_a_full_run(write_sweep, build_dir):
    sw = load_sweep(write_sweep(GRID.replace("keep_logs: failed", "keep_logs: none")))
    c = sw.cases()[1]
    task = {
        "id": c.id,
        "index": c.index,
        "values": c.values,
        "scenario": c.scenario,
        "path": str(sw.base.path),
        "keep_logs": "none",
        "build_dir": str(build_dir),
    }
    full = run_case(task)
    lean = [run_case(dict(task, reuse=True)) for _ in range(2)]  # fresh, then reset instances
    for rec in lean:
        assert rec["status"] == full["status"] == "ok" and rec["files"] == {}
        assert rec["kpis"] == full["kpis"] and rec["expect"] == full["expect"]


@pytest.mark.slow
def test_the_table_is_the_same_with_and_without_reuse(write_sweep, tmp_path):
    path = write_sweep(GRID)
    tables = {}
    for reuse in (False, True):
        run_sweep(path, tmp_path / f"out-{reuse}", workers=2, plots=False, reuse=reuse)
        tables[reuse] = pd.read_csv(tmp_path / f"out-{reuse}" / "results.csv").drop(columns=VOLATILE)
    assert tables[True].to_csv() == tables[False].to_csv()  # results.csv, byte for byte but the clock


@pytest.mark.slow
def test_a_hung_case_is_recorded_and_its_worker_replaced(write_sweep, tmp_path):
    text = CRASH.replace("[none, segfault, none, exit, none]", "[none, hang, none]").replace(
        "[0.05, 0.06, 0.07, 0.08, 0.09]", "[0.05, 0.06, 0.07]"
    )
    df = run_sweep(write_sweep(text), tmp_path / "out", workers=1, plots=False, allow_code=True, case_timeout=4.0)
    assert list(df["status"]) == ["ok", "timeout", "ok"]
    err = df["error"][1]
    assert err.startswith("the run took longer than the case timeout of 4 s at step ") and "of 500" in err
    assert 4.0 <= df["wall_s"][1] < 10.0


class _Adapter:
    def __init__(self, fails: bool) -> None:
        self.fails, self.closed = fails, False

    def reset(self) -> None:
        if self.fails:
            raise RuntimeError("fmi2Reset returned Error")

    def close(self) -> None:
        self.closed = True


def test_an_instance_that_does_not_reset_is_freed(tmp_path):
    pool = InstancePool()
    key: Any = ("x.fmu", 1, 1, "coSimulation", "plant", object, "[]")
    bad, good = _Adapter(True), _Adapter(False)
    pool.give(key, bad, str(tmp_path / "a"))
    pool.give(key, good, str(tmp_path / "b"))
    assert bad.closed and not good.closed and pool.stats["reset_failed"] == 1
    assert pool.take(key) == (good, str(tmp_path / "b")) and pool.take(key) is None


def test_a_vendor_fmus_reset_is_not_trusted_unless_asked(tiny_fmu):
    """The tiny FMU's generationTool is not ours: a pool by default gives it fresh instances (a
    vendor's faulty fmi2Reset would change the numbers silently); trusting every tool reuses it."""
    from cosim.fmi.file import inspect_fmu
    from cosim.fmi.reuse import InstancePool, own_generators

    info = inspect_fmu(tiny_fmu)
    assert info.description.generationTool == "cosim tests" and own_generators()
    assert not InstancePool().admits(info)
    assert InstancePool(("",)).admits(info)
    assert InstancePool(("cosim",)).admits(info)
