"""Plant benchmark: microseconds per evaluation of (M, bias, J) in C and through the twin,
per FMU doStep at 1 ms, and (when installed) Pinocchio's crba + rnea + Jacobian as yardstick.

Run: ``python benchmarks/bench_plant.py``.  Figures are medians of repeated runs in one
process on this machine; compare them as ratios.
"""

from __future__ import annotations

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


def median_us(fn, number, repeat=7):
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def bench_c():
    gen = HERE / "plant" / "generated"
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "bench.c"
        src.write_text(C_BENCH)
        lib = Path(tmp) / "bench.so"
        subprocess.run(["gcc", *[f for f in CFLAGS if f != "-Werror"], "-shared", f"-I{gen}",
                        "-o", str(lib), str(src), str(gen / "plant_model.c"), "-lm"], check=True)
        fn = ctypes.CDLL(str(lib)).bench
        fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_int]
        return statistics.median(fn(200000) for _ in range(7))


def bench_fmu():
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = str(build_fmu(FMUS[0]))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="plant",
                    instanceName="bench")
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


def main():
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


if __name__ == "__main__":
    main()
