"""Estimator figures: Fig 13 (time for L1_hat to settle within 1 cm from three guesses), RMS
errors of both load estimators in scenario 2's uncontrolled swing with noise on, the same under
a saturated PD on the true platform position (the closed loop's large, fast wrench), and
microseconds per estimator doStep through fmpy.

Run: ``python benchmarks/bench_estimator.py [--stop 60] [--P-propagation 0|1]``.  The plant FMU drives the
estimator at 1 ms (tests/fmus/estimator/loop.py); wrench inputs are zero except in the PD runs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, tests included

from fmus.build import FMUS, build_all  # noqa: E402
from tests.fmus.estimator.loop import SaturatedPlatformPD, run, time_to_converge  # noqa: E402

NAMES = {0: "platform EKF + eq 33 (load_estimator=0)", 1: "full EKF (load_estimator=1)"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--stop", type=float, default=60.0, help="length of the RMS runs, s")
    parser.add_argument("--from", dest="t_from", type=float, default=10.0,
                        help="RMS over t >= this, s")
    parser.add_argument("--P-propagation", dest="P_propagation", type=int, choices=(0, 1),
                        default=1, help="the estimator's P_propagation: 0 Riccati RK4, "
                        "1 discrete (default)")
    args = parser.parse_args(argv)
    extra = {"P_propagation": args.P_propagation}
    print(f"P_propagation = {args.P_propagation}")
    with tempfile.TemporaryDirectory() as tmp:
        fmus = {spec.name: path for spec, path in zip(FMUS, build_all(Path(tmp)))}
        print("Fig 13: time until |L1_hat - 0.75| < 1 cm for good (s); last value (m)")
        print(f"{'estimator':42s} " + " ".join(f"{g:>16}" for g in ("0.65", "0.75", "0.85")))
        for variant in (0, 1):
            cells = []
            for guess in (0.65, 0.75, 0.85):
                r = run(fmus, 25.0, {"load_estimator": variant, "L1_guess": guess, **extra})
                tc = time_to_converge(r.t, r.L1_hat, 0.75, 0.01)
                cells.append(f"{tc:6.2f} ({r.L1_hat[-1]:.4f})")
            print(f"{NAMES[variant]:42s} " + " ".join(f"{c:>16}" for c in cells))
        print("\nUnder a saturated PD on the true platform position (8 s): time until "
              "|L1_hat - 0.75| < 1 cm for good (s); last value (m); RMS q error over t >= 1 s")
        for variant in (0, 1):
            cells = []
            for guess in (0.65, 0.75, 0.85):
                r = run(fmus, 8.0, {"load_estimator": variant, "L1_guess": guess, **extra},
                        wrench=SaturatedPlatformPD())
                tc = time_to_converge(r.t, r.L1_hat, 0.75, 0.01)
                cells.append(f"{tc:6.2f} ({r.L1_hat[-1]:.4f})")
            eq, _ = r.rms(1.0)
            print(f"{NAMES[variant]:42s} " + " ".join(f"{c:>16}" for c in cells)
                  + "  q: " + " ".join(f"{v:.4f}" for v in eq))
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
