"""A random campaign killed half-way (SIGTERM) and resumed ends with every run exactly once.

    python benchmarks/sweep_resume.py [--runs 1000] [--duration 2.0] [--workers 2]

Runs ``slungload sweep`` on a random campaign of ``--runs`` cases of the default system cut to
``--duration`` s (initial q uniform in +-0.3 rad, load log-uniform in [0.5, 50] kg), sends
SIGTERM when half the runs are in the journal, checks the table written at the interruption,
resumes with ``--resume`` and checks that the final table has ``--runs`` rows, no duplicated
case or id, and that the journal's first part was kept as it was.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

SWEEP = """\
name: resume_check
base: default
set: {{simulation.duration: {duration}, expect: []}}
random:
  samples: {runs}
  seed: 13
  axes:
    - {{key: initial_state.q, uniform: [-0.3, 0.3], size: 7}}
    - {{key: plant.m_load, loguniform: [0.5, 50]}}
keep_logs: none
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="sweep-resume-"))
    path = tmp / "campaign.yaml"
    path.write_text(SWEEP.format(runs=args.runs, duration=args.duration))
    out = tmp / "out"
    cmd = [
        sys.executable,
        "-m",
        "cosim.run.cli",
        "sweep",
        str(path),
        "--out",
        str(out),
        "--workers",
        str(args.workers),
        "--no-plots",
    ]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = out / "journal.jsonl"
    while proc.poll() is None:
        if journal.exists() and journal.read_bytes().count(b"\n") >= args.runs // 2:
            proc.send_signal(signal.SIGTERM)
            break
        time.sleep(0.05)
    rc = proc.wait()
    t_cut = time.perf_counter() - t0
    kept = journal.read_text().splitlines()
    cut = pd.read_csv(out / "results.csv")
    print(
        f"interrupted after {t_cut:.1f} s: exit {rc}, {len(kept)} runs in the journal, {len(cut)} rows in results.csv"
    )
    t1 = time.perf_counter()
    rc2 = subprocess.run(
        [*cmd, "--resume"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False
    ).returncode
    t_res = time.perf_counter() - t1
    lines = journal.read_text().splitlines()
    df = pd.read_csv(out / "results.csv")
    ids = [json.loads(x)["id"] for x in lines]
    ok = (
        rc == 130
        and len(cut) == len(kept)
        and lines[: len(kept)] == kept
        and len(df) == args.runs
        and df["case"].tolist() == list(range(args.runs))
        and df["id"].is_unique
        and len(set(ids)) == len(ids) == args.runs
    )
    print(
        f"resumed in {t_res:.1f} s: exit {rc2}, {len(lines)} journal lines, {len(df)} rows, "
        f"{df['case'].nunique()} distinct cases, {df['id'].nunique()} distinct ids; statuses "
        f"{df['status'].value_counts().to_dict()}; {'OK' if ok else 'FAILED'}; load average {os.getloadavg()}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
