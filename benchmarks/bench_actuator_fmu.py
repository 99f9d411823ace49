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

``--before DIR`` first compares, in this one process, the actuator FMUs of another build (DIR
holds ``actuator_planar6.fmu`` and ``actuator_omni8.fmu``, e.g. main's ``build/fmus``) with this
tree's, timed inside C (benchmarks/bench_fmu_driver.c: fmi2SetReal of u_cmd, fmi2SetBoolean of
motor_ok when it changes, fmi2DoStep; no Python in the timed region) on the inputs of real runs:
the commands and failures recorded in the default, fig12 and table3_s2_omni scenarios (every
step, 20 s at 1 kHz), and the default run's command held at 1 s (unsaturated) and at its first
saturated step.  Per step the minimum over ``--replay-reps`` passes is taken; the table gives the
mean over the steps, over the saturated and the unsaturated ones (by the recorded ``saturated``
flag), before, after and their ratio.

    python benchmarks/bench_actuator_fmu.py [--cases 400] [--reps 15] [--before DIR]
"""

from __future__ import annotations

import argparse
import ctypes as ct
import os
import subprocess
import sys
import tempfile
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

from fmus.build import CFLAGS, FMUS, build_fmu  # noqa: E402

H = 1e-3
DRIVER = HERE / "bench_fmu_driver.c"
#: scenario (relative to the checkout) -> actuator kind; the replayed runs of ``--before``
REPLAYS = (
    ("default", "slungload/default_scenario.yaml", "planar6"),
    ("fig12", "scenarios/fig12_motor_failure.yaml", "planar6"),
    ("table3_s2_omni", "scenarios/table3_s2_omni.yaml", "omni8"),
)


class Actuator:
    """An instantiated actuator FMU with its value references resolved once."""

    def __init__(self, spec, F_max, mode):
        path = str(build_fmu(spec))
        md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = sum(1 for v in md.modelVariables if v.name.startswith("F_motor["))
        start = {v.name: v.starts() for v in spec.contract().variables}["A"]
        self.shape = (len(start) // self.n, self.n)
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=extract(path),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="bench",
        )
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
        self.out_vr = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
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


def record_inputs(rel):
    """u_cmd, motor_ok and saturated of every step of one scenario run (this tree)."""
    import yaml

    from cosim.api import simulate_scenario

    path = HERE.parent / rel
    doc = yaml.safe_load(path.read_text())
    doc.setdefault("logging", {})["rate"] = 1000
    doc.pop("expect", None)
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as out:
        os.chdir(path.parent)
        try:
            rec = simulate_scenario(doc, out).result
        finally:
            os.chdir(cwd)
    U = np.column_stack([rec[f"controller.{n}"] for n in ("F_x", "F_y", "tau_z")])
    n_motor = sum(1 for n in rec.names if n.startswith("actuator.motor_ok["))
    OK = np.column_stack([rec[f"actuator.motor_ok[{i + 1}]"] for i in range(n_motor)])
    return U, OK.astype(np.int32), np.asarray(rec["actuator.saturated"], dtype=bool)


def replay_driver(tmp):
    """bench_fmu_driver.c compiled with the FMUs' flags, its replay function typed."""
    lib = Path(tmp) / "libbenchfmu.so"
    subprocess.run(["gcc", *CFLAGS, "-shared", str(DRIVER), "-o", str(lib)], check=True)
    L = ct.CDLL(str(lib))
    vp, dp, up, ip = ct.c_void_p, ct.POINTER(ct.c_double), ct.POINTER(ct.c_uint), ct.POINTER(ct.c_int)
    L.fmu_bench_replay.argtypes = [vp, vp, vp, vp, up, dp, up, ct.c_int, ip, ct.c_int, ct.c_double, ct.c_double, dp]
    L.fmu_bench_replay.restype = ct.c_int
    return L


def replay(L, path, U, OK, reps):
    """Per-step time (us, min over ``reps`` passes) of one FMU on the input sequence U, OK."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="replay",
    )
    fmu.instantiate(loggingOn=False)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    u_vr = (ct.c_uint * 3)(*[vr[f"u_cmd[{j}]"] for j in (1, 2, 3)])
    n_ok = OK.shape[1]
    ok_vr = (ct.c_uint * n_ok)(*[vr[f"motor_ok[{i + 1}]"] for i in range(n_ok)])
    U = np.ascontiguousarray(U, dtype=float)
    OK = np.ascontiguousarray(OK, dtype=np.int32)
    n = len(U)
    t = np.empty((reps, n))
    fn = [ct.cast(getattr(fmu.dll, name), ct.c_void_p) for name in ("fmi2DoStep", "fmi2SetReal", "fmi2SetBoolean")]
    for r in range(reps):
        bad = L.fmu_bench_replay(
            *fn,
            fmu.component,
            u_vr,
            U.ctypes.data_as(ct.POINTER(ct.c_double)),
            ok_vr,
            n_ok,
            OK.ctypes.data_as(ct.POINTER(ct.c_int)),
            n,
            r * n * H,
            H,
            t[r].ctypes.data_as(ct.POINTER(ct.c_double)),
        )
        assert bad == 0, f"{bad} FMI calls failed"
    fmu.terminate()
    fmu.freeInstance()
    return t.min(axis=0) / 1e3


def compare_builds(before, reps):
    """The table of ``--before``: that build's actuator FMUs vs this tree's on recorded runs."""
    after = {spec.name: build_fmu(spec) for spec in FMUS if spec.name.startswith("actuator_")}
    cases = []
    for key, rel, kind in REPLAYS:
        U, OK, sat = record_inputs(rel)
        cases.append((f"{key} run", kind, U, OK, sat))
        if key == "default":
            held = np.repeat(U[1000:1001], 5000, axis=0)
            cases.append(("default held at 1 s", kind, held, OK[:5000], np.repeat(sat[1000], 5000)))
            k = int(np.argmax(sat))
            cases.append(
                (
                    f"default held at {k / 1000:.3f} s",
                    kind,
                    np.repeat(U[k : k + 1], 5000, axis=0),
                    OK[:5000],
                    np.repeat(sat[k], 5000),
                )
            )
    print(
        f"actuator doStep vs {before}, timed in C (set u_cmd + doStep), us per step, "
        f"min of {reps} passes per step, mean over the steps"
    )
    hdr = (
        f"{'inputs':28s} {'fmu':8s} {'steps':>6s} {'sat %':>6s} {'before':>7s} {'after':>7s} "
        f"{'ratio':>6s} {'sat: before':>12s} {'after':>7s} {'unsat: before':>14s} {'after':>7s}"
    )
    print(hdr)
    print("-" * len(hdr))
    with tempfile.TemporaryDirectory() as tmp:
        L = replay_driver(tmp)
        for name, kind, U, OK, sat in cases:
            tb = replay(L, Path(before) / f"actuator_{kind}.fmu", U, OK, reps)
            ta = replay(L, after[f"actuator_{kind}"], U, OK, reps)

            def part(t, mask):
                return f"{t[mask].mean():7.2f}" if mask.any() else f"{'-':>7s}"

            print(
                f"{name:28s} {kind:8s} {len(U):6d} {100 * sat.mean():6.2f} {tb.mean():7.2f} "
                f"{ta.mean():7.2f} {ta.mean() / tb.mean():6.2f} {part(tb, sat):>12s} {part(ta, sat)} "
                f"{part(tb, ~sat):>14s} {part(ta, ~sat)}"
            )
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=400)
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--before",
        type=Path,
        default=None,
        help="folder of another build's actuator FMUs to compare with (e.g. main's build/fmus)",
    )
    ap.add_argument("--replay-reps", type=int, default=5)
    args = ap.parse_args()
    if args.before is not None:
        compare_builds(args.before, args.replay_reps)
    rng = np.random.default_rng(args.seed)
    print(f"{args.cases} inputs x {args.reps} reps per row; doStep at h = 1 ms via fmpy; us")
    hdr = f"{'fmu':18s} {'mode':10s} {'median':>7s} {'worst':>7s} {'mask change':>12s} {'(worst)':>8s} {'cycle':>7s}"
    print(hdr)
    print("-" * len(hdr))
    for spec in FMUS:
        if not spec.name.startswith("actuator_"):
            continue
        for mode, mname in ((0, "weighted"), (1, "direction")):
            steady, change, cycle = bench(spec, mode, args.cases, args.reps, rng)
            print(
                f"{spec.name:18s} {mname:10s} {np.median(steady):7.2f} {steady.max():7.2f} "
                f"{np.median(change):12.2f} {change.max():8.2f} {np.median(cycle):7.2f}"
            )


if __name__ == "__main__":
    main()
