"""The local worker pool: a plain script that starts a sweep at import is told about the main guard."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SWEEP = """\
name: tiny
base: short.yaml
set: {simulation.duration: 0.05}
grid:
  - {key: plant.m_load, values: [1.4, 14]}
"""

SCRIPT = """\
import cosim.sweep
{guard}df = cosim.sweep.run_sweep({sweep!r}, {out!r}, workers=2, plots=False)
{guard}print("statuses", list(df["status"]))
"""


def _run_script(tmp_path: Path, sweep: Path, guarded: bool, build_dir: Path) -> subprocess.CompletedProcess:
    guard = "    " if guarded else ""
    text = SCRIPT.format(guard=guard, sweep=str(sweep), out=str(tmp_path / "out"))
    if guarded:
        text = text.replace("import cosim.sweep\n", 'import cosim.sweep\nif __name__ == "__main__":\n')
    script = tmp_path / "campaign.py"
    script.write_text(text)
    env = {**os.environ, "SLUNGLOAD_BUILD_DIR": str(build_dir)}
    return subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )


@pytest.mark.slow
def test_a_script_without_the_main_guard_gets_an_error_naming_it(write_sweep, tmp_path, build_dir):
    """Before: six ``crashed`` rows and no error (each worker re-imported the script and died)."""
    done = _run_script(tmp_path, write_sweep(SWEEP), guarded=False, build_dir=build_dir)
    assert done.returncode == 1, done.stdout
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("cosim.errors.CosimError: a sweep worker process died before it started"), last
    assert 'if __name__ == "__main__":' in last and "campaign.py" in last
    assert "statuses" not in done.stdout


@pytest.mark.slow
def test_the_same_script_with_the_guard_runs_the_sweep(write_sweep, tmp_path, build_dir):
    done = _run_script(tmp_path, write_sweep(SWEEP), guarded=True, build_dir=build_dir)
    assert done.returncode == 0, done.stderr
    assert "statuses ['ok', 'ok']" in done.stdout
