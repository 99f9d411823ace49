"""Sweep throughput: runs per second with 1 and 2 local workers and on a local Dask cluster.

    python benchmarks/bench_sweep.py [--runs 16] [--duration 2.0]

A grid of ``--runs`` cases of the built-in default system (``plant.m_load`` from 1.4 to 14 kg)
cut to ``--duration`` s; each configuration runs into a fresh folder. Prints the wall time, the
runs per second, the mean wall time inside a run (``wall_s``) and, for Dask, the cluster's
start-up time.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

SWEEP = """\
name: bench
base: default
set: {{simulation.duration: {duration}, expect: []}}
grid:
  - {{key: plant.m_load, linspace: {{start: 1.4, stop: 14, num: {runs}}}}}
keep_logs: none
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=2.0)
    args = ap.parse_args()
    from cosim.sweep import run_sweep
    from cosim.sweep.execute import DaskPool

    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    path = tmp / "bench.yaml"
    path.write_text(SWEEP.format(duration=args.duration, runs=args.runs))
    t = time.perf_counter()
    pool = DaskPool(None, 2)
    print(f"Dask LocalCluster(2 processes) start-up: {pool.startup_s:.2f} s "
          f"(measured around the constructor: {time.perf_counter() - t:.2f} s)")
    t = time.perf_counter()
    pool.close()
    print(f"Dask LocalCluster close: {time.perf_counter() - t:.2f} s")
    for label, kw in (("local, 1 worker", {"workers": 1}), ("local, 2 workers", {"workers": 2}),
                      ("dask local cluster, 2 workers", {"workers": 2, "dask": True})):
        t = time.perf_counter()
        df = run_sweep(path, tmp / label.replace(" ", "_").replace(",", ""), plots=False, **kw)
        wall = time.perf_counter() - t
        print(f"{label}: {len(df)} runs of {args.duration:g} s in {wall:.2f} s = {len(df) / wall:.2f} runs/s "
              f"({60 * len(df) / wall:.0f} runs/min); mean wall inside a run {df['wall_s'].mean():.3f} s; "
              f"statuses {df['status'].value_counts().to_dict()}")


if __name__ == "__main__":
    main()
