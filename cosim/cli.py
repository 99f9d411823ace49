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
    if args.scenario is not None:
        return _run_scenario(args)
    return _run_plant_only(args)


def _progress_bar(stream):
    """A minimal progress bar on ``stream`` (a terminal); none when it is not a terminal."""
    if not stream.isatty():
        return None

    def show(k: int, n: int) -> None:
        frac = k / n if n else 1.0
        stream.write(f"\r[{'#' * int(40 * frac):<40}] {100 * frac:5.1f} %")
        stream.flush()

    return show


def _run_scenario(args) -> int:
    from cosim import errors
    from cosim.run import run_scenario

    try:
        outcome = run_scenario(args.scenario, args.out, progress=_progress_bar(sys.stderr))
    except errors.CosimError as exc:
        if sys.stderr.isatty():
            sys.stderr.write("\n")
        print(f"error: {exc}", file=sys.stderr)
        if getattr(exc, "outcome", None) is not None:
            print(f"partial results in {args.out} (run.mcap, kpis.json, timing.json)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted; partial results in {args.out}", file=sys.stderr)
        return 130
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    t = outcome.result.timing
    print(f"{outcome.kpis.get('status')}: {t.simulated_s:g} s simulated in {t.wall_s:.3g} s "
          f"({t.us_per_macro_step:.1f} us per macro step); files in {args.out}")
    for o in outcome.expectations:
        print(("  ok    " if o.passed else "  FAIL  ") + o.text)
    return 0 if outcome.ok else 1


def _cmd_validate(args) -> int:
    from cosim.run import validate_scenarios

    bad = 0
    for path, problems in validate_scenarios(args.scenarios).items():
        if problems:
            bad += 1
            print(f"{path}: {len(problems)} problem{'s' if len(problems) > 1 else ''}")
            for p in problems:
                print(f"  - {p}")
        else:
            print(f"{path}: ok")
    return 1 if bad else 0


def _cmd_inspect(args) -> int:
    from cosim import errors
    from cosim.fmu_file import check_fmu, format_info, inspect_fmu

    try:
        info = inspect_fmu(args.fmu)
    except errors.CosimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_info(info))
    problems = check_fmu(info)
    for p in problems:
        print(f"  problem: {p}")
    return 1 if problems else 0


def _run_plant_only(args) -> int:
    """Plant-only run (until the default system is complete): scenario 2's initial state, no control."""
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
    r = sub.add_parser("run", help="run a scenario (without one: the default, plant only for now)")
    r.add_argument("scenario", nargs="?", help="scenario YAML file")
    r.add_argument("--out", default="out", help="output folder (default: out)")
    r.add_argument("--stop-time", type=float, default=20.0, help="simulated seconds (default run only)")
    r.set_defaults(func=_cmd_run)
    v = sub.add_parser("validate", help="check scenario files; list every problem, exit 1 on any")
    v.add_argument("scenarios", nargs="+", help="scenario YAML files")
    v.set_defaults(func=_cmd_validate)
    i = sub.add_parser("inspect", help="show an FMU's variables, causalities, units, platforms, capabilities")
    i.add_argument("fmu", help="FMU file")
    i.set_defaults(func=_cmd_inspect)
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
