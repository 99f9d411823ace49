"""Estimator figures: Fig 13 (time for L1_hat to settle within 1 cm from three guesses), RMS
errors of both load estimators in scenario 2's uncontrolled swing with noise on, the same under
a saturated PD on the true platform position (the closed loop's large, fast wrench), and
microseconds per estimator doStep through fmpy.

Run: ``python benchmarks/bench_estimator.py [--stop 60] [--P-propagation 0|1|2|3] [--before FMU]
[--speed-only]``.  The plant FMU drives the estimator at 1 ms (tests/fmus/estimator/loop.py);
wrench inputs are zero except in the PD runs.  The speed table steps a "before" estimator FMU
(default: main's build, ``/work/main/build/fmus/estimator.fmu``, when it exists) and this
checkout's on the same recorded plant outputs (scenario 2's swing, 5 s) in one process: CPU
microseconds per doStep (best of 5 repeats alternated between the FMUs and modes, the doStep
call alone), each variant, and the ratio.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, tests included

from fmus.build import FMUS, build_fmu, default_build_dir  # noqa: E402
from tests.fmus.estimator.loop import (  # noqa: E402
    SCENARIO2,
    SENSOR_NAMES,
    SaturatedPlatformPD,
    run,
    time_to_converge,
)
from tests.fmus.plant.fmu_driver import Slave  # noqa: E402

NAMES = {0: "platform EKF + eq 33 (load_estimator=0)", 1: "full EKF (load_estimator=1)"}
#: main's estimator FMU, the default "before" of the speed table
MAIN_FMU = Path("/work/main/build/fmus/estimator.fmu")


def record_inputs(plant_fmu, stop=5.0, h=1e-3) -> np.ndarray:
    """The plant's sensor outputs at every step of scenario 2's swing (rows k = t / h)."""
    pl = Slave(
        plant_fmu, {**{f"q_start[{i + 1}]": v for i, v in enumerate(SCENARIO2)}, "n_substeps": 2}, instance="plant"
    )
    pl.initialize()
    src = [pl.vr[n] for n in SENSOR_NAMES]
    rows = []
    for k in range(int(round(stop / h))):
        rows.append(pl.fmu.getReal(src))
        pl.fmu.doStep(k * h, h)
    pl.close()
    return np.asarray(rows)


def us_per_step(fmu, params, inputs, h=1e-3, repeat=3) -> float:
    """CPU microseconds per estimator doStep on ``inputs`` (best of ``repeat`` runs)."""
    best = float("inf")
    for _ in range(repeat):
        es = Slave(fmu, params, instance="estimator")
        es.initialize()
        dst = [es.vr[n] for n in SENSOR_NAMES]
        rows = [list(r) for r in inputs]
        busy = 0.0
        for k, row in enumerate(rows):
            es.fmu.setReal(dst, row)
            tic = time.process_time()
            es.fmu.doStep(k * h, h)
            busy += time.process_time() - tic
        es.close()
        best = min(best, busy / len(rows) * 1e6)
    return best


def speed_table(before, after, plant, repeat=5) -> None:
    """us per doStep of ``before`` (P_propagation 1) and ``after`` (this checkout's FMU,
    P_propagation 1, 2, 3), both variants, alternated ``repeat`` times."""
    inputs = record_inputs(plant)
    print(
        f"\nSpeed: CPU us per estimator doStep, {len(inputs)} steps of scenario 2's swing, best of {repeat}"
        " alternated"
        f"\n  before: {before}\n  after:  {after}"
    )
    print(f"{'estimator':42s} {'P_propagation':>13s} {'before':>8s} {'after':>8s} {'ratio':>6s}")
    for variant in (0, 1):
        base = {"load_estimator": variant}
        # the variants alternated, repeat by repeat (the machine's load drifts), best of each
        runs = ([(before, 1)] if before else []) + [(after, mode) for mode in (1, 2, 3)]
        best = [float("inf")] * len(runs)
        for _ in range(repeat):
            for i, (fmu, mode) in enumerate(runs):
                best[i] = min(best[i], us_per_step(fmu, {**base, "P_propagation": mode}, inputs, repeat=1))
        t0 = best[0] if before else float("nan")
        for (_, mode), t1 in zip(runs[-3:], best[-3:]):
            print(f"{NAMES[variant]:42s} {f'1 -> {mode}':>13s} {t0:8.2f} {t1:8.2f} {t1 / t0:6.2f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--stop", type=float, default=60.0, help="length of the RMS runs, s")
    parser.add_argument("--from", dest="t_from", type=float, default=10.0, help="RMS over t >= this, s")
    parser.add_argument(
        "--P-propagation",
        dest="P_propagation",
        type=int,
        choices=(0, 1, 2, 3),
        default=None,
        help="the estimator's P_propagation: 0 Riccati RK4, "
        "1 discrete, 2 discrete with the transition held between corrections "
        "3 P over each correction interval in one transition (default: the FMU's default)",
    )
    parser.add_argument(
        "--before",
        type=Path,
        default=MAIN_FMU if MAIN_FMU.exists() else None,
        help="estimator FMU to time against this checkout's (default: main's build)",
    )
    parser.add_argument("--speed-only", action="store_true", help="only the speed table")
    args = parser.parse_args(argv)
    extra = {} if args.P_propagation is None else {"P_propagation": args.P_propagation}
    print(f"P_propagation = {'the default' if args.P_propagation is None else args.P_propagation}")
    build = default_build_dir()  # stamp-skipped: only what changed is rebuilt
    fmus = {spec.name: build_fmu(spec, build) for spec in FMUS if spec.name in ("plant", "estimator")}
    speed_table(args.before, fmus["estimator"], fmus["plant"])
    if args.speed_only:
        return 0
    print("Fig 13: time until |L1_hat - 0.75| < 1 cm for good (s); last value (m)")
    print(f"{'estimator':42s} " + " ".join(f"{g:>16}" for g in ("0.65", "0.75", "0.85")))
    for variant in (0, 1):
        cells = []
        for guess in (0.65, 0.75, 0.85):
            r = run(fmus, 25.0, {"load_estimator": variant, "L1_guess": guess, **extra})
            tc = time_to_converge(r.t, r.L1_hat, 0.75, 0.01)
            cells.append(f"{tc:6.2f} ({r.L1_hat[-1]:.4f})")
        print(f"{NAMES[variant]:42s} " + " ".join(f"{c:>16}" for c in cells))
    print(
        "\nUnder a saturated PD on the true platform position (8 s): time until "
        "|L1_hat - 0.75| < 1 cm for good (s); last value (m); RMS q error over t >= 1 s"
    )
    for variant in (0, 1):
        cells = []
        for guess in (0.65, 0.75, 0.85):
            r = run(fmus, 8.0, {"load_estimator": variant, "L1_guess": guess, **extra}, wrench=SaturatedPlatformPD())
            tc = time_to_converge(r.t, r.L1_hat, 0.75, 0.01)
            cells.append(f"{tc:6.2f} ({r.L1_hat[-1]:.4f})")
        eq, _ = r.rms(1.0)
        print(
            f"{NAMES[variant]:42s} " + " ".join(f"{c:>16}" for c in cells) + "  q: " + " ".join(f"{v:.4f}" for v in eq)
        )
    print(f"\nRMS errors over t in [{args.t_from:g}, {args.stop:g}] s (rad, rad/s)")
    header = " ".join(f"{f'q{i + 1}':>7}" for i in range(7))
    for variant in (0, 1):
        r = run(fmus, args.stop, {"load_estimator": variant, **extra})
        eq, eqd = r.rms(args.t_from)
        sel = r.t >= args.t_from
        print(f"\n{NAMES[variant]}: {r.us_per_step:.1f} us per doStep")
        print(f"{'':14s}{header}")
        print(f"{'q error':14s}" + " ".join(f"{v:7.4f}" for v in eq))
        print(f"{'qd error':14s}" + " ".join(f"{v:7.4f}" for v in eqd))
    print(f"{'swing q':14s}" + " ".join(f"{v:7.4f}" for v in np.sqrt(np.mean(r.q[sel] ** 2, 0))))
    print(f"{'swing qd':14s}" + " ".join(f"{v:7.4f}" for v in np.sqrt(np.mean(r.qd[sel] ** 2, 0))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
