"""The application's subcommands of ``slungload``: ``build``, ``report``, ``analyze``, ``export-controller``.

``build`` makes our FMUs, ``report`` runs the studies beside the paper, ``analyze`` is the
linear analysis of our plant, ``export-controller`` a scenario's law as a controller FMU.

Declared to the engine's command line (:mod:`cosim.run.cli`) under the entry-point group
``cosim.commands``: each ``add_*`` function adds one subcommand to the parser.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

__all__ = ["add_build", "add_report", "add_analyze", "add_export_controller"]


def _cmd_build(args) -> int:
    from fmus.build import FMI_VERSIONS, build_all

    versions = FMI_VERSIONS if args.fmi == "all" else (int(args.fmi),)
    for path in build_all(Path(args.build_dir) if args.build_dir else None, force=args.force, fmi=versions):
        print(path)
    return 0


def _cmd_report(args) -> int:
    from cosim import errors
    from cosim.run.outputs import check_out_dir
    from slungload.report import write_report

    try:
        check_out_dir(args.out)
    except errors.CosimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    folder = Path(args.scenarios)
    if not folder.is_dir() or not any(folder.glob("*.yaml")):
        print(
            f"error: --scenarios {args.scenarios}: {'no scenario files in' if folder.is_dir() else 'no folder'} "
            f"{folder.resolve()}; the studies are the checkout's scenarios/ folder: give its path "
            "(slungload report --scenarios PATH/scenarios)",
            file=sys.stderr,
        )
        return 2
    try:
        path = write_report(
            args.scenarios,
            args.out,
            args.only,
            progress=lambda name: print(f"running {name}", file=sys.stderr, flush=True),
        )
    except errors.CosimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


def _cmd_analyze(args) -> int:
    import warnings

    from cosim import errors
    from slungload.analysis.report import analyze, write_analysis

    steps = ["linearization, modes, margins"] + (["the FMU cross-check"] if not args.no_fmu_check else [])
    steps += ["the parameter sweeps (--no-sweeps skips them)"] if not args.no_sweeps else []
    print(f"analyzing {args.scenario or 'the default scenario'}: {', '.join(steps)} ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # they are collected in the report's "warnings"
            analysis = analyze(args.scenario, sweeps=not args.no_sweeps, fmu_check=not args.no_fmu_check)
            print(
                f"analyzed in {time.perf_counter() - t0:.1f} s; writing {args.out}"
                + ("" if args.no_plots else " (analysis.json and the plots)")
                + " ...",
                file=sys.stderr,
                flush=True,
            )
            files = write_analysis(analysis, args.out, plots=not args.no_plots)
    except errors.CosimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rep = analysis.report
    cl = rep.get("closed_loop")
    if cl:
        d = cl["dominant"]
        print(
            f"{rep['scenario']}: dominant closed-loop pair {d['re']:.4g} +- {d['im']:.4g}j "
            f"(zeta {d['zeta']:.3g}, settling 1 % in {d['settling_time_1pct_s']:.3g} s)"
        )
    for w in rep.get("warnings", []):
        print(f"  warning: {w}")
    print("files: " + ", ".join(str(f) for f in files))
    return 0


def _cmd_export_controller(args) -> int:
    from cosim import errors
    from slungload.export_controller import export_controller

    try:
        done = export_controller(args.scenario, args.out, fmi=int(args.fmi))
    except errors.CosimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"{done.path}: FMI {done.fmi} Co-Simulation FMU of the {done.law} law (slow {done.slow}"
        f"{', integral action' if done.integral else ''}); its parameters' start values are the "
        f"scenario's gains, reference and nominal model"
    )
    return 0


def add_build(sub) -> None:
    """``slungload build``: build every FMU of the project."""
    b = sub.add_parser("build", help="build every FMU into the build cache's fmus/ folder (it prints each FMU's path)")
    b.add_argument(
        "--build-dir",
        help="build folder (default: $SLUNGLOAD_BUILD_DIR, else the per-user cache ~/.cache/slungload/VERSION-KEY/)",
    )
    b.add_argument("--force", action="store_true", help="rebuild even when unchanged")
    b.add_argument(
        "--fmi",
        choices=("2", "3", "all"),
        default="2",
        help="FMI version: 2 (default; BUILD/fmus/NAME.fmu), 3 (BUILD/fmus/fmi3/NAME.fmu) "
        "or all (both, the model compiled once)",
    )
    b.set_defaults(func=_cmd_build)


def add_report(sub) -> None:
    """``slungload report``: run every study scenario and write report.md."""
    rep = sub.add_parser("report", help="run every study scenario and write report.md beside the paper")
    rep.add_argument("--out", default="report", help="output folder (default: report)")
    rep.add_argument("--scenarios", default="scenarios", help="folder of study scenarios (default: scenarios)")
    rep.add_argument("--only", help="run only the scenarios whose name contains this")
    rep.set_defaults(func=_cmd_report)


def add_analyze(sub) -> None:
    """``slungload analyze``: the linear analysis of a scenario."""
    a = sub.add_parser(
        "analyze",
        help="linear analysis: modes, eigenvalues, margins, sweeps (without a scenario: the built-in default of run)",
    )
    a.add_argument("scenario", nargs="?", help="scenario YAML file")
    a.add_argument("--out", default="out", help="output folder (default: out)")
    a.add_argument("--no-sweeps", action="store_true", help="skip the parameter sweeps")
    a.add_argument("--no-plots", action="store_true", help="write analysis.json only")
    a.add_argument(
        "--no-fmu-check", action="store_true", help="skip the plant FMU's finite-difference linearization cross-check"
    )
    a.set_defaults(func=_cmd_analyze)


def add_export_controller(sub) -> None:
    """``slungload export-controller``: a scenario's control law as a Co-Simulation FMU."""
    ec = sub.add_parser(
        "export-controller",
        help="write a scenario's control law (composite or "
        "superposition) as a Co-Simulation FMU with its gains and nominal model as parameters",
    )
    ec.add_argument("scenario", help="scenario YAML file")
    ec.add_argument("out", help="the FMU to write")
    ec.add_argument("--fmi", choices=("2", "3"), default="2", help="FMI version (default 2)")
    ec.set_defaults(func=_cmd_export_controller)
