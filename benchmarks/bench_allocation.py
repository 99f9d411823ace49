#!/usr/bin/env python3
"""Per-allocation cost of fmus/actuator/allocation.c.

Timing is done *inside C* (benchmarks/bench_alloc_driver.c, compiled only
here, -O2 plus the project's strict flags): every alloc_solve() call is
bracketed by clock_gettime(CLOCK_MONOTONIC) and the measured timer overhead
is subtracted, so ctypes overhead is excluded entirely.

For each input the minimum over the repetitions is taken (the cost of that
input with preemption / cache-miss noise removed); the table reports the
median and the worst of these over the inputs ("worst-case input").  The
raw per-call p99 / max over all calls (including OS noise on the shared
machine) and the mean of all calls are printed as well.

Inputs: the mix of the test-suite generator -- attainable, saturated,
and random failure masks; F_max in {9, 20, 60, 120} N is set per input
group.

Rows "cold" time alloc_solve; "warm same set" time alloc_solve_warm given
the bound state of the input's own solution (the saturated set unchanged
since the last step: the FMU's common case); "warm unrelated" give it the
state the previous, unrelated input left (the set changes at nearly every
call: the corrections and the cold fallback).  "warm %" is the share of
calls the warm start verified.

    python benchmarks/bench_allocation.py [--cases 400] [--reps 25]
"""

from __future__ import annotations

import argparse
import ctypes as ct
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from fmus.actuator import alloc_ctypes as ac  # noqa: E402

DRIVER = Path(__file__).resolve().parent / "bench_alloc_driver.c"


def make_inputs(cfg, n_cases, rng):
    A = cfg.matrix
    m, n = A.shape
    Fmax = cfg.F_max
    U = np.zeros((n_cases, m))
    OK = np.ones((n_cases, n), dtype=np.int32)
    for c in range(n_cases):
        if rng.random() < 0.5:
            OK[c, rng.choice(n, int(rng.integers(1, 3)), replace=False)] = 0
        k = rng.random()
        if k < 0.3:
            U[c] = A @ (rng.uniform(0, Fmax, n) * OK[c])
        else:
            scale = Fmax * (rng.uniform(0.02, 0.3) if k < 0.5 else rng.uniform(0.3, 6))
            if m == 3:
                U[c] = rng.normal(size=3) * [1, 1, 0.4] * scale
            else:
                U[c, [0, 1, 5]] = rng.normal(size=3) * [1, 1, 0.4] * scale
    return U, OK


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=400)
    ap.add_argument("--reps", type=int, default=25)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        lib = ac.build(tmp, extra_sources=[DRIVER], name="libbench.so")
        L = lib.lib
        dp, ip = ct.POINTER(ct.c_double), ct.POINTER(ct.c_int)
        L.alloc_bench_run.argtypes = [ct.POINTER(ac.AllocConfig), dp, ip, ct.c_int, ct.c_int, dp, dp]
        L.alloc_bench_run.restype = ct.c_int
        L.alloc_bench_timer_overhead_ns.restype = ct.c_double
        L.alloc_bench_run_warm.argtypes = [ct.POINTER(ac.AllocConfig), dp, ip, ct.c_int, ct.c_int, ct.c_int, dp, dp, ip]
        L.alloc_bench_run_warm.restype = ct.c_int
        print(
            f"timer overhead (subtracted): "
            f"{L.alloc_bench_timer_overhead_ns():.0f} ns; "
            f"{args.cases} inputs x {args.reps} reps per row; times in us"
        )
        hdr = (
            f"{'config':8s} {'mode':10s} {'solver':15s} {'median':>7s} {'worst':>7s} "
            f"{'p99 raw':>8s} {'max raw':>8s} {'mean':>7s} {'warm %':>7s}"
        )
        print(hdr)
        print("-" * len(hdr))
        rng = np.random.default_rng(args.seed)
        for kind in ("planar6", "omni8"):
            for mode, mname in ((0, "weighted"), (1, "direction")):
                groups = []
                for Fmax in (9.0, 20.0, 60.0, 120.0):
                    cfg = getattr(lib, kind)(Fmax, mode)
                    U, OK = make_inputs(cfg, args.cases // 4, rng)
                    groups.append((cfg, np.ascontiguousarray(U), np.ascontiguousarray(OK, dtype=np.int32)))
                for solver in ("cold", "warm same set", "warm unrelated"):
                    per_input, raw, warm, calls = [], [], 0, 0
                    for cfg, U, OK in groups:
                        nc = len(U)
                        t = np.zeros((nc, args.reps))
                        chk, nw = ct.c_double(), ct.c_int()
                        if solver == "cold":
                            bad = L.alloc_bench_run(
                                ct.byref(cfg),
                                U.ctypes.data_as(dp),
                                OK.ctypes.data_as(ip),
                                nc,
                                args.reps,
                                t.ctypes.data_as(dp),
                                ct.byref(chk),
                            )
                        else:
                            bad = L.alloc_bench_run_warm(
                                ct.byref(cfg),
                                U.ctypes.data_as(dp),
                                OK.ctypes.data_as(ip),
                                nc,
                                args.reps,
                                int(solver == "warm unrelated"),
                                t.ctypes.data_as(dp),
                                ct.byref(chk),
                                ct.byref(nw),
                            )
                            warm += nw.value
                        calls += nc * args.reps
                        assert bad == 0, f"{bad} calls failed"
                        per_input.append(t.min(axis=1))
                        raw.append(t.ravel())
                    pi = np.concatenate(per_input) / 1e3
                    rw = np.concatenate(raw) / 1e3
                    share = f"{100 * warm / calls:7.1f}" if solver != "cold" else f"{'-':>7s}"
                    print(
                        f"{kind:8s} {mname:10s} {solver:15s} {np.median(pi):7.2f} {pi.max():7.2f} "
                        f"{np.percentile(rw, 99):8.2f} {rw.max():8.2f} {rw.mean():7.2f} {share}"
                    )


if __name__ == "__main__":
    main()
