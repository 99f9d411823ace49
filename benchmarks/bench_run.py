"""What a user waits for: the default 20 s ``slungload run`` in parts, and the MCAP log's cost per row.

Run: ``python benchmarks/bench_run.py [--repeat 3] [--no-cold] [--log-before REV]``.

1. The run, each part timed inside a fresh process (wall clock, best of ``--repeat``; the machine
   may be shared: contention only adds), the build cache warm: Python's start-up, the imports
   (``cosim.run.cli``, the run's modules, the entry points), the scenario's load and validation, the
   FMU loading and set-up (the warm cache's stamps checked, the FMUs instantiated and
   initialized, the controller's library loaded), the loop (its MCAP log shown apart), the KPIs,
   ``plots.png`` (matplotlib's import and the figure) and the files written after the loop (the log
   finalized, ``kpis.json``, ``timing.json``).
   The whole ``slungload run`` command is timed too, end to end.
2. The cold build once: the same set-up into an empty per-user cache (every FMU, twin library
   and native helper the default run needs compiled), unless ``--no-cold``.
3. The MCAP log per logged row of the default system's signals as a run records them (every 20 ms
   of ``--rows`` x 20 ms of the default run; block channels alone, and with the scene channel
   ``slungload run`` adds; chunks flushed every 0.5 s simulated as in a run), CPU time: this tree's logger and, with
   ``--log-before REV``, the logger of git revision ``REV`` in the same process.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time
t_start = time.perf_counter()
import cosim.run.cli, cosim.run.runner, cosim.master, cosim.observe.mcaplog
from cosim import plugins
from slungload.defaults import DEFAULT_SCENARIO
for group in ("cosim.kpis", "cosim.channels", "cosim.system", "cosim.controllers"):
    plugins.load(group)
t_imports = time.perf_counter()
from cosim.scenario.load import load_scenario
sc = load_scenario(DEFAULT_SCENARIO)
t_scenario = time.perf_counter()
parts = {"assemble": 0.0, "loop": 0.0, "log": 0.0, "kpis": 0.0, "plots": 0.0}
real_assemble, real_run, real_log = cosim.run.runner.assemble, cosim.master.Master.run, cosim.observe.mcaplog.McapLogger.__call__
real_kpis, real_load_one = cosim.run.runner.compute_kpis, cosim.run.runner.plugins.load_one
def kpis(*a, **k):
    t = time.perf_counter(); out = real_kpis(*a, **k); parts["kpis"] += time.perf_counter() - t; return out
def load_one(group, *a, **k):   # the plot function: its import (matplotlib) and its call
    if group != "cosim.plots":
        return real_load_one(group, *a, **k)
    t = time.perf_counter(); fn = real_load_one(group, *a, **k); parts["plots"] += time.perf_counter() - t
    def timed(*a, **k):
        t = time.perf_counter(); out = fn(*a, **k); parts["plots"] += time.perf_counter() - t; return out
    return timed
cosim.run.runner.compute_kpis, cosim.run.runner.plugins.load_one = kpis, load_one
def assemble(*a, **k):
    t = time.perf_counter(); out = real_assemble(*a, **k); parts["assemble"] += time.perf_counter() - t; return out
def run(self, *a, **k):
    t = time.perf_counter(); out = real_run(self, *a, **k); parts["loop"] += time.perf_counter() - t; return out
def log(self, *a, **k):
    t = time.perf_counter(); real_log(self, *a, **k); parts["log"] += time.perf_counter() - t
cosim.run.runner.assemble, cosim.master.Master.run, cosim.observe.mcaplog.McapLogger.__call__ = assemble, run, log
t = time.perf_counter()
cosim.run.runner.run_scenario(sc, sys.argv[1], plots=True)
total = time.perf_counter() - t
print(json.dumps({"imports": t_imports - t_start, "scenario": t_scenario - t_imports, "setup": parts["assemble"],
                  "loop": parts["loop"], "log": parts["log"], "kpis": parts["kpis"], "plots": parts["plots"],
                  "files": total - parts["assemble"] - parts["loop"] - parts["kpis"] - parts["plots"]}))
"""


def _env(cache: Path | None = None) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if cache is not None:  # an empty per-user cache of its own, no SLUNGLOAD_BUILD_DIR
        env.pop("SLUNGLOAD_BUILD_DIR", None)
        env["XDG_CACHE_HOME"] = str(cache)
    return env


def staged_run(out: Path, env: dict[str, str]) -> dict[str, float]:
    """One fresh process running the default scenario, each part timed (seconds)."""
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", _CHILD, str(out)], env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t
    parts = json.loads(res.stdout.strip().splitlines()[-1])
    parts["python"] = wall - sum(v for k, v in parts.items() if k != "log")
    parts["total"] = wall
    parts["stderr"] = res.stderr  # type: ignore[assignment]
    return parts


def command_run(out: Path, env: dict[str, str]) -> float:
    """``slungload run --out OUT`` end to end (seconds of wall clock)."""
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "cosim.run.cli", "run", "--out", str(out)], env=env, capture_output=True, check=True
    )
    return time.perf_counter() - t


def _module_at(rev: str, path: str, name: str):
    """The file ``path`` of git revision ``rev`` loaded as module ``name`` (``cosim._before`` imports
    relative to our ``cosim``)."""
    text = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{rev}:{path}"], capture_output=True, text=True, check=True
    ).stdout
    file = Path(tempfile.mkdtemp()) / f"{name.rpartition('.')[2]}.py"
    file.write_text(text)
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def log_cost(rev: str | None, rows: int, repeat: int) -> tuple[float, float]:
    """CPU microseconds per logged row of the default system's signals: block channels alone, and
    with the scene channel (best of ``repeat``)."""
    from cosim.observe.mcaplog import McapLogger as cls
    from cosim.run.runner import _channels
    from cosim.scenario.assemble import assemble
    from cosim.scenario.load import load_scenario
    from slungload.defaults import DEFAULT_SCENARIO

    asm = assemble(load_scenario(DEFAULT_SCENARIO))
    names = asm.master.names
    scene = _channels(asm)
    if rev is not None:  # that revision's logger and scene channel
        cls = _module_at(rev, "cosim/observe/mcaplog.py", "cosim._mcaplog_before").McapLogger
        old = _module_at(rev, "slungload/scene.py", "slungload._scene_before")
        scene = [old.SceneChannel(names, ch.lengths) for ch in scene]
    record = asm.master.run(n_steps=20 * rows)  # the run's own signals, recorded at the scenario's 50 Hz
    times, values = record.time[:rows], record.values[:rows]
    out = []
    for extra in ([], scene):
        best = float("inf")
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as tmp:
                log = cls(Path(tmp) / "run.mcap", names, extra=extra)
                start = time.process_time()
                for t, signals in zip(times, values):
                    log(float(t), signals)
                log.close()
                best = min(best, (time.process_time() - start) / len(times) * 1e6)
        out.append(best)
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-cold", action="store_true", help="skip the cold build (about 90 s to 3 min)")
    ap.add_argument("--log-before", metavar="REV", help="also time the MCAP logger of git revision REV")
    ap.add_argument("--rows", type=int, default=1000, help="rows logged per MCAP figure (at most 1000: 20 s)")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cache = tmp / "cache"
        if not args.no_cold:
            cold = staged_run(tmp / "cold", _env(cache))
            lines = [x for x in str(cold["stderr"]).splitlines() if x.startswith("building")]
            print(f"cold build into an empty cache: set-up {cold['setup']:.1f} s (run {cold['total']:.1f} s in all)")
            for line in lines:
                print(f"  {line}")
        env = _env(cache)
        staged_run(tmp / "warmup", env)  # the cache warm (built above, or now)
        runs = [staged_run(tmp / f"w{i}", env) for i in range(args.repeat)]
        best = {k: min(r[k] for r in runs) for k in runs[0] if k != "stderr"}
        cmd = min(command_run(tmp / f"c{i}", env) for i in range(args.repeat))
        os.environ.pop("SLUNGLOAD_BUILD_DIR", None)  # the log's figures in this process: the same warm cache
        os.environ["XDG_CACHE_HOME"] = str(cache)
        logs = [
            (label, *log_cost(rev, args.rows, args.repeat))
            for label, rev in ([(f"before ({args.log_before})", args.log_before)] if args.log_before else [])
            + [("this tree", None)]
        ]
    print(
        f"\nslungload run, default scenario (20 s at 1 kHz, log 50 Hz, plots), warm cache, wall s "
        f"(best of {args.repeat}):"
    )
    rows = [
        ("python start-up", "python"),
        ("imports", "imports"),
        ("scenario load + validate", "scenario"),
        ("FMU loading + set-up", "setup"),
        ("the loop", "loop"),
        ("  of which the MCAP log", "log"),
        ("KPIs (from the record)", "kpis"),
        ("plots.png (matplotlib's import and the figure)", "plots"),
        ("writing files (log finalized, kpis, timing)", "files"),
    ]
    for label, key in rows:
        print(f"  {label:48s} {best[key]:7.3f}")
    print(f"  {'sum of the best parts':48s} {sum(best[k] for _, k in rows if k != 'log'):7.3f}")
    print(f"  {'`slungload run` command, end to end':48s} {cmd:7.3f}")

    print(f"\nMCAP log, CPU us per logged row ({args.rows} rows, best of {args.repeat}):")
    for label, blocks, scene in logs:
        print(
            f"  {label:16s} block channels {blocks:7.1f}   with the scene {scene:7.1f}   "
            f"(at 50 Hz per 1 ms step: {blocks / 20:.2f} / {scene / 20:.2f})"
        )


if __name__ == "__main__":
    main()
