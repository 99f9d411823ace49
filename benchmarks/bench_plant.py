"""Plant benchmark: microseconds per evaluation of (M, bias, J) in C and through the twin,
per FMU doStep at 1 ms, and (when installed) Pinocchio's crba + rnea + Jacobian as yardstick.

Then main's plant FMU against this tree's, in one process: us per ``fmi2DoStep`` called from a
compiled loop (no Python per step), the two FMUs alternating run by run, medians and the ratio.

Run: ``python benchmarks/bench_plant.py [--main PATH]`` (default ``/work/main/build/fmus/plant.fmu``;
skipped when that file does not exist).  Figures are medians of repeated runs in one process on
this machine; compare them as ratios.
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

from fmus.build import CFLAGS, FMUS, HERE, build_fmu
from fmus.plant.twin import PlantTwin

C_BENCH = r"""
#include <stdio.h>
#include <time.h>
#include "plant_model.h"
double bench(int n) {
    double q[7] = {0.1, 0.2, 0.3, 0.1, 0.2, -0.1, 0.3}, qd[7] = {0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1};
    double p[12] = {0.75, 0.75, 0.75, 0.15, 0.32, 0.1, 0, 4.06, 0.0646, 0.0646, 0.0682, 1.4};
    double g[3] = {0, 0, -9.81}, M[49], h[7], J[21], sink = 0;
    struct timespec a, b;
    int i;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (i = 0; i < n; i++) {
        q[0] = 1e-7 * i;
        plant_model_mass_matrix(q, p, M);
        plant_model_bias(q, qd, p, g, h);
        plant_model_jacobian(q, p, J);
        sink += M[3] + h[2] + J[5];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    if (sink == 12345.678) printf("!");
    return ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n / 1e3;
}
"""


C_LOOP = r"""
#include <time.h>
typedef int (*DoStep)(void *, double, double, int);
/* us per call of n doSteps of h from t0; -1 when one fails */
double loop(DoStep f, void *c, double t0, double h, int n) {
    struct timespec a, b;
    int k;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; k++) {
        if (f(c, t0 + k * h, h, 1) != 0) return -1.0;
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    return ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n / 1e3;
}
"""

MAIN_FMU = Path("/work/main/build/fmus/plant.fmu")


def median_us(fn, number, repeat=7):
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def bench_c():
    gen = HERE / "plant" / "generated"
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "bench.c"
        src.write_text(C_BENCH)
        lib = Path(tmp) / "bench.so"
        subprocess.run(
            [
                "gcc",
                *[f for f in CFLAGS if f != "-Werror"],
                "-shared",
                f"-I{gen}",
                "-o",
                str(lib),
                str(src),
                str(gen / "plant_model.c"),
                "-lm",
            ],
            check=True,
        )
        fn = ctypes.CDLL(str(lib)).bench
        fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_int]
        return statistics.median(fn(200000) for _ in range(7))


def bench_fmu():
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = str(build_fmu(FMUS[0]))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="plant", instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["q_start[1]"], vr["q_start[6]"]], [0.15, -0.1])
    fmu.exitInitializationMode()
    n, h = 5000, 1e-3
    t0 = time.perf_counter()
    for k in range(n):
        fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    us = (time.perf_counter() - t0) / n * 1e6
    fmu.terminate()
    fmu.freeInstance()
    return us


def _plant_slave(path, name):
    """An initialized FMI 2.0 slave of the plant FMU at ``path`` (swinging from q1 = 0.15, q6 = -0.1)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="plant", instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["q_start[1]"], vr["q_start[6]"]], [0.15, -0.1])
    fmu.exitInitializationMode()
    return fmu


def bench_dostep_pair(before: Path, after: Path, n=2000, repeat=61):
    """us per fmi2DoStep at 1 ms of two plant FMUs from a compiled loop, alternating run by run
    (each instance continues its trajectory); returns ((median, min) before, (median, min) after).
    On a shared machine the minimum over many short runs is the steadier figure."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "loop.c"
        src.write_text(C_LOOP)
        lib_path = Path(tmp) / "loop.so"
        subprocess.run(["gcc", "-O2", "-fPIC", "-shared", "-o", str(lib_path), str(src)], check=True)
        loop = ctypes.CDLL(str(lib_path)).loop
        loop.restype = ctypes.c_double
        loop.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        slaves = [_plant_slave(before, "before"), _plant_slave(after, "after")]
        try:
            fns = [ctypes.cast(s.dll.fmi2DoStep, ctypes.c_void_p).value for s in slaves]
            times = ([], [])
            t = [0.0, 0.0]
            for _ in range(repeat):
                for i, (s, f) in enumerate(zip(slaves, fns)):
                    us = loop(f, s.component, t[i], 1e-3, n)
                    if us < 0:
                        raise RuntimeError(f"fmi2DoStep failed in the {('main', 'new')[i]} plant FMU")
                    times[i].append(us)
                    t[i] += n * 1e-3
        finally:
            for s in slaves:
                s.terminate()
                s.freeInstance()
        return tuple((statistics.median(ts), min(ts)) for ts in times)


def bench_pinocchio():
    try:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from tests.reference.pinocchio_plant import PinocchioPlant
    except ImportError:
        return None
    pp = PinocchioPlant()
    q, qd = np.full(7, 0.1), np.full(7, 0.1)

    def call():
        pp.mass_matrix(q)
        pp.bias(q, qd)
        pp.jacobian(q)

    return median_us(call, 5000)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--main", type=Path, default=MAIN_FMU, help="main's plant FMU (the 'before')")
    parser.add_argument("--steps", type=int, default=2000, help="doSteps per timed run")
    parser.add_argument("--only-dostep", action="store_true", help="only main's vs this tree's doStep")
    args = parser.parse_args(argv)
    if args.only_dostep:
        return bench_main_vs_new(args.main, args.steps)
    q, qd = np.full(7, 0.1), np.full(7, 0.1)
    tc, tp = PlantTwin(backend="c"), PlantTwin(backend="python")
    rows = [
        ("C: M + bias + J (generated, -O2)", bench_c()),
        ("twin 'c' via ctypes: dynamics_terms", median_us(lambda: tc.dynamics_terms(q, qd), 20000)),
        ("twin 'c' via ctypes: forward_dynamics", median_us(lambda: tc.forward_dynamics(q, qd), 20000)),
        ("twin 'python': dynamics_terms", median_us(lambda: tp.dynamics_terms(q, qd), 200)),
        ("plant FMU doStep at 1 ms (1 RK4 substep), via fmpy", bench_fmu()),
    ]
    pin = bench_pinocchio()
    if pin is not None:
        rows.append(("pinocchio from Python: crba + rnea + J", pin))
    width = max(len(r[0]) for r in rows)
    base = rows[0][1]
    for name, us in rows:
        print(f"{name:<{width}}  {us:9.2f} us   {us / base:8.1f} x C")
    bench_main_vs_new(args.main, args.steps)


def bench_main_vs_new(main_fmu: Path, steps: int):
    """Print us per doStep of main's plant FMU and of this tree's, and their ratio."""
    if not main_fmu.exists():
        print(f"(main's plant FMU {main_fmu} not found: main vs this tree skipped)")
        return
    (b_med, b_min), (a_med, a_min) = bench_dostep_pair(main_fmu, build_fmu(FMUS[0]), n=steps)
    print("plant doStep at 1 ms from a compiled loop (us per step; main's FMU vs this tree's):")
    for what, b, a in (("median", b_med, a_med), ("minimum", b_min, a_min)):
        print(f"  {what:<8} main {b:6.2f}   this tree {a:6.2f}   ratio {a / b:.3f} ({b / a:.2f}x faster)")


if __name__ == "__main__":
    main()
