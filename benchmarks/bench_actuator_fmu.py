#!/usr/bin/env python3
"""Microseconds per actuator-FMU doStep through fmpy (allocation + lag + eq 9 + eq 34 + FMI).

Inputs: the mix of ``bench_allocation.py`` (attainable, saturated, random failure masks;
F_max in {9, 20, 60, 120} N per group).  For every input the inputs are set once and
``doStep`` is timed ``reps`` times with ``time.perf_counter_ns`` around the fmpy call; the
first step after a change of ``motor_ok`` also runs the span test and its logging, so it is
reported on its own ("mask change").  Steady steps take the minimum over the repetitions of
each input (OS noise removed); the table gives the median and the worst of those over the
inputs.  "cycle" is what a master pays per step: set u_cmd, doStep, get every Real output,
with value references resolved once.

    python benchmarks/bench_actuator_fmu.py [--cases 400] [--reps 15]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from bench_allocation import make_inputs  # noqa: E402

from fmus.build import FMUS, build_fmu  # noqa: E402

H = 1e-3


class Actuator:
    """An instantiated actuator FMU with its value references resolved once."""

    def __init__(self, spec, F_max, mode):
        path = str(build_fmu(spec))
        md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = sum(1 for v in md.modelVariables if v.name.startswith("F_motor["))
        start = {v.name: v.starts() for v in spec.contract().variables}["A"]
        self.shape = (len(start) // self.n, self.n)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="bench")
        self.fmu.instantiate(loggingOn=False)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.setReal([self.vr["F_max"]], [F_max])
        self.fmu.setInteger([self.vr["mode"]], [mode])
        self.fmu.exitInitializationMode()
        self.A = np.reshape(start, self.shape)
        self.F_max = F_max
        self.u_vr = [self.vr[f"u_cmd[{j}]"] for j in (1, 2, 3)]
        self.ok_vr = [self.vr[f"motor_ok[{i + 1}]"] for i in range(self.n)]
        self.out_vr = [v.valueReference for v in md.modelVariables
                       if v.causality == "output" and v.type == "Real"]
        self.k = 0
        self.rows = [0, 1, 2] if self.shape[0] == 3 else [0, 1, 5]

    def config(self):
        return SimpleNamespace(matrix=self.A, F_max=self.F_max)

    def step(self):
        t0 = time.perf_counter_ns()
        self.fmu.doStep(currentCommunicationPoint=self.k * H, communicationStepSize=H)
        t1 = time.perf_counter_ns()
        self.k += 1
        return (t1 - t0) / 1e3

    def cycle(self, u):
        t0 = time.perf_counter_ns()
        self.fmu.setReal(self.u_vr, u)
        self.fmu.doStep(currentCommunicationPoint=self.k * H, communicationStepSize=H)
        self.fmu.getReal(self.out_vr)
        t1 = time.perf_counter_ns()
        self.k += 1
        return (t1 - t0) / 1e3

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def bench(spec, mode, cases, reps, rng):
    steady, change, cycle = [], [], []
    for F_max in (9.0, 20.0, 60.0, 120.0):
        act = Actuator(spec, F_max, mode)
        U, OK = make_inputs(act.config(), cases // 4, rng)
        U = U[:, act.rows]
        prev = np.ones(act.n, dtype=np.int32)
        for u, ok in zip(U, OK):
            act.fmu.setReal(act.u_vr, list(u))
            if not np.array_equal(ok, prev):
                act.fmu.setBoolean(act.ok_vr, [bool(v) for v in ok])
                change.append(act.step())
                prev = ok
            steady.append(min(act.step() for _ in range(reps)))
            cycle.append(min(act.cycle(list(u)) for _ in range(reps)))
        act.close()
    return np.array(steady), np.array(change), np.array(cycle)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=400)
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"{args.cases} inputs x {args.reps} reps per row; doStep at h = 1 ms via fmpy; us")
    hdr = (f"{'fmu':18s} {'mode':10s} {'median':>7s} {'worst':>7s} {'mask change':>12s} "
           f"{'(worst)':>8s} {'cycle':>7s}")
    print(hdr)
    print("-" * len(hdr))
    for spec in FMUS:
        if not spec.name.startswith("actuator_"):
            continue
        for mode, mname in ((0, "weighted"), (1, "direction")):
            steady, change, cycle = bench(spec, mode, args.cases, args.reps, rng)
            print(f"{spec.name:18s} {mname:10s} {np.median(steady):7.2f} {steady.max():7.2f} "
                  f"{np.median(change):12.2f} {change.max():8.2f} {np.median(cycle):7.2f}")


if __name__ == "__main__":
    main()
