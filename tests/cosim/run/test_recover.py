"""``recover`` after a kill: the killed run's temporary files removed, its wall time from the files, its plot."""

from __future__ import annotations

import json
import os

import numpy as np

from cosim.observe.mcaplog import McapLogger
from cosim.run import cli
from cosim.run.outputs import LOCK_NAME, PARTIAL_MCAP
from cosim.run.runner import recover_run

META = {"name": "s", "step": "0.01", "duration": "1.0", "t0": "0.0", "run_id": "r1"}
START = 1_700_000_000.0  # the killed run's start (its lock file's time), whole seconds: exact in st_mtime


def _killed_run(folder, *, partial: bool = True) -> None:
    """A run killed at t = 0.39 s: its lock file naming it, its log flushed up to then, not finalized."""
    lock = folder / LOCK_NAME
    lock.write_text("pid 4242, run id r1\n")
    os.utime(lock, (START, START))
    path = folder / PARTIAL_MCAP
    log = McapLogger(path, ["plant.q[1]", "plant.q[2]"], flush_every_s=0.1, metadata=META)
    for k in range(40):
        log(0.01 * k, np.array([0.1 * np.cos(k / 5), -0.1 * np.sin(k / 5)]))
    killed = path.read_bytes()
    log.close()
    path.write_bytes(killed)
    os.utime(path, (START + 12.5, START + 12.5))  # its last chunk written 12.5 s after the start


def test_recover_reports_the_wall_time_the_files_give_not_zero(tmp_path):
    """Before: ``wall_s: 0`` (and a real-time factor of 0) for every recovered run."""
    _killed_run(tmp_path)
    rec = recover_run(tmp_path)
    assert rec.wall_s == 12.5  # exact: both times are whole or half seconds
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["wall_s"] == 12.5 and timing["wall_s_from"].startswith("file times")
    assert timing["simulated_s"] == 0.3  # the last complete chunk (0.1 s each) ends at 0.3 s


def test_recover_without_the_killed_runs_lock_says_null_not_zero(tmp_path):
    _killed_run(tmp_path)
    (tmp_path / LOCK_NAME).write_text("pid 1, run id someone-else\n")
    recover_run(tmp_path)
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["wall_s"] is None and timing["realtime_factor"] is None


def test_a_kill_while_plotting_leaves_litter_that_recover_removes_and_replaces_by_the_plot(tmp_path, capsys):
    """The run's log, kpis.json and timing.json were complete; the plot's 0-byte temporary was not."""
    _killed_run(tmp_path)
    recover_run(tmp_path)  # the complete files of the run, as a run writes them before its plot
    (tmp_path / "plots.png").unlink(missing_ok=True)
    litter = tmp_path / ".tmp-0a1b2c3d4e5f-plots.png"
    litter.write_bytes(b"")
    assert cli.main(["recover", str(tmp_path)]) == 0
    said = capsys.readouterr().out
    assert "removed 1 temporary file(s) of the killed run; plots.png written" in said, said
    assert not litter.exists()
    assert (tmp_path / "plots.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
