"""The ``slungload`` command line: thin subcommands over library functions."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["main"]

#: Scenario 2 of the paper (Table I): initial perturbation of platform and load, rad.
DEFAULT_Q0 = (0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15)


def _cmd_build(args) -> int:
    from fmus.build import build_all

    for path in build_all(Path(args.build_dir) if args.build_dir else None, force=args.force):
        print(path)
    return 0


def _cmd_run(args) -> int:
    """Plant-only run (until the orchestrator lands): scenario 2's initial state, no control."""
    import numpy as np
    from fmpy import simulate_fmu

    from fmus.build import build_fmu, FMUS

    fmu = build_fmu(FMUS[0])
    start = {f"q_start[{i + 1}]": v for i, v in enumerate(DEFAULT_Q0)}
    start["n_substeps"] = 2
    names = [f"q[{i}]" for i in range(1, 8)] + ["E_total"]
    res = simulate_fmu(str(fmu), stop_time=args.stop_time, step_size=1e-3,
                       output_interval=1e-3, start_values=start, output=names)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    np.savetxt(out / "plant.csv", np.column_stack([res[n] for n in ["time", *names]]),
               delimiter=",", header=",".join(["time", *names]), comments="")
    e = res["E_total"]
    summary = {
        "fmu": str(fmu),
        "stop_time_s": float(res["time"][-1]),
        "energy_relative_drift": float(abs(e[-1] - e[0]) / abs(e[0])),
        "q_final_rad": {n: float(res[n][-1]) for n in names[:7]},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="slungload", description=(
        "Co-simulation of a cable-suspended multirotor platform carrying a slung load."))
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="build every FMU into build/fmus/")
    b.add_argument("--build-dir", help="build folder (default: $SLUNGLOAD_BUILD_DIR or ./build)")
    b.add_argument("--force", action="store_true", help="rebuild even when unchanged")
    b.set_defaults(func=_cmd_build)
    r = sub.add_parser("run", help="run the default scenario (plant only, for now)")
    r.add_argument("--out", default="out", help="output folder (default: out)")
    r.add_argument("--stop-time", type=float, default=20.0, help="simulated seconds")
    r.set_defaults(func=_cmd_run)
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
