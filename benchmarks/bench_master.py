"""Master benchmark: fmpy.simulate_fmu on the plant alone vs our master, microseconds per step.

Run: ``python benchmarks/bench_master.py [--duration 20] [--repeat 3] [--before /work/main]``. All
figures come from one process on this machine (best of ``--repeat`` runs; ``--before``: one more
process with that checkout's code); compare them as differences. Issue 14's list:

- (a) ``fmpy.simulate_fmu`` on the plant, 20 s at 1 ms (fmpy's own loop, recording every step);
- (b) today's full loop: the default system of ``slungload run`` (plant, actuator map and
  estimator FMUs, the composite controller, all at 1 kHz; no log file) with one C call per phase
  per step and the law called from Python (``Master.native_steps = native_blocks = False``);
  (b0) the same with ``--before``'s code;
- (c) the new full loop: the law a native block in the compiled run, several macro steps per C
  call (the default); (d) the same without the estimator;
- (e) the plant with a user's Python PD block at 1 ms;
- (f) the all-FMU loop (plant, actuator, controller FMU, controller read after doStep) in our
  master and in OSP libcosim (when libcosimpy is installed);
- the costs: the per-step calls instead of the multi-step one, the NaN/inf checks (on minus
  off), the in-memory record at 1 kHz instead of 50 Hz, and the MCAP log of ``slungload run`` at
  50 Hz and 1 kHz ((c) with the listener minus without).

Other figures: a bare loop over fmpy's high-level API, a bare ctypes loop with preallocated
arrays (the FMU's own cost with batched I/O), our master on the plant alone (the master's
overhead per FMU step is that minus the ctypes loop), the Python block's overhead per call, the
default law alone, each FMU of (c) alone (its read and step, one C call each, its inputs held at
their values 1 s into the run: an approximation of its cost in the loop, which depends on the
inputs), and the controller's variants without the estimator (law in C, in Python, the exported
controller FMU).

Every variant runs once per round, the rounds interleaved, and each figure is its best round
(the machine may be shared: contention only adds). The clock is the process's CPU time
(``--clock wall`` for wall time); a master's figure covers its loop, not the FMUs' set-up.
"""

from __future__ import annotations

import argparse
import ctypes
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave

from cosim.blocks import PythonBlock
from cosim.fmi.block import FmuBlock
from cosim.fmi.file import extract_fmu, inspect_fmu
from cosim.master import Event, Master
from cosim.system import System
from fmus.build import FMUS, build_fmu

H = 1e-3
#: The clock of every figure: CPU time of this process by default (``--clock wall``: wall time).
CLOCK = [time.process_time]
Q0 = {f"q_start[{i + 1}]": v for i, v in enumerate((0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15))}


class PD(PythonBlock):
    """A small numpy PD law on (q, qd) -> wrench, standing in for a controller."""

    input_ports = {"q": 7, "qd": 7}
    output_ports = {"F_x": 1, "F_y": 1, "tau_z": 1}

    def __init__(self, name: str, step_size: float) -> None:
        super().__init__(name, step_size)
        rng = np.random.default_rng(0)
        self.K = 1e-3 * rng.standard_normal((3, 14))
        self.x = np.zeros(14)

    def step(self, t, inputs):
        self.x[:7] = inputs["q"]
        self.x[7:] = inputs["qd"]
        u = -self.K @ self.x
        return {"F_x": u[0], "F_y": u[1], "tau_z": u[2]}


def bench_simulate_fmu(fmu: Path, n: int) -> float:
    t = CLOCK[0]()
    fmpy.simulate_fmu(
        str(fmu),
        stop_time=n * H,
        step_size=H,
        output_interval=H,
        start_values=Q0,
        output=[f"q[{i}]" for i in range(1, 8)],
    )
    return (CLOCK[0]() - t) / n * 1e6


def _open(fmu: Path, tmp: str) -> tuple[FMU2Slave, object]:
    info = inspect_fmu(fmu)
    extract_fmu(info, tmp)
    md = info.description
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=tmp, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="b"
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    slave.setReal([vrs[k] for k in Q0], list(Q0.values()))
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave, vrs


def bench_fmpy_api(fmu: Path, n: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        slave, vrs = _open(fmu, tmp)
        vin = [vrs[k] for k in ("F_x", "F_y", "tau_z")]
        vout = [vrs[f"q[{i}]"] for i in range(1, 8)] + [vrs[f"qd[{i}]"] for i in range(1, 8)]
        u = [0.0, 0.0, 0.0]
        t = CLOCK[0]()
        for k in range(n):
            slave.setReal(vin, u)
            slave.doStep(k * H, H)
            slave.getReal(vout)
        dt = CLOCK[0]() - t
        slave.terminate()
        slave.freeInstance()
    return dt / n * 1e6


def bench_ctypes(fmu: Path, n: int, n_in: int, n_out: int) -> float:
    """Raw batched calls: ``n_in`` inputs set, ``n_out`` outputs read per step, as the master does."""
    with tempfile.TemporaryDirectory() as tmp:
        slave, vrs = _open(fmu, tmp)
        md_in = [vrs[k] for k in ("F_x", "F_y", "tau_z")][:n_in]
        md_out = [
            v
            for k, v in vrs.items()
            if k.split("[")[0]
            in (
                "q",
                "qd",
                "p_platform",
                "euler_platform",
                "v_platform_body",
                "imu_load_acc",
                "imu_load_gyro",
                "E_total",
            )
        ][:n_out]
        vin = (ctypes.c_uint * len(md_in))(*md_in)
        vout = (ctypes.c_uint * len(md_out))(*md_out)
        uin = np.zeros(len(md_in))
        yout = np.zeros(len(md_out))
        pin = uin.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        pout = yout.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        dll, comp = slave.dll, slave.component
        set_, step, get = dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal
        t = CLOCK[0]()
        for k in range(n):
            set_(comp, vin, len(md_in), pin)
            step(comp, k * H, H, 1)
            get(comp, vout, len(md_out), pout)
        dt = CLOCK[0]() - t
        slave.terminate()
        slave.freeInstance()
    return dt / n * 1e6


def bench_master(
    fmu: Path, n: int, with_controller: bool, check: bool = True, native_steps: bool = True
) -> tuple[float, int, int]:
    plant = FmuBlock("plant", fmu, H, parameters=Q0)
    blocks = [plant]
    conns = []
    if with_controller:
        blocks.append(PD("controller", H))
        conns = [
            ("plant.q", "controller.q"),
            ("plant.qd", "controller.qd"),
            ("controller.F_x", "plant.F_x"),
            ("controller.F_y", "plant.F_y"),
            ("controller.tau_z", "plant.tau_z"),
        ]
    # alone, the wrench inputs are driven by events (zero), so the master sets them every step
    events = [] if with_controller else [Event(0.0, f"plant.{w}", 0.0) for w in ("F_x", "F_y", "tau_z")]
    m = Master(System(blocks, conns), H, log_every=10, events=events, check_finite=check)
    m.native_steps = native_steps
    n_in = plant._n[0] + plant._n[1]  # real inputs it writes per step (known once the master set up)
    return _run_us(m, n), n_in, len(plant.outputs)


def _default_master(
    remove: tuple[str, ...] = (),
    log_rate: float | None = None,
    backend: str | None = None,
    controller_fmu: Path | None = None,
    feedthrough: bool = True,
):
    """The master of the built-in default scenario (optionally without ``remove``d blocks).

    ``backend`` sets the law's backend; ``controller_fmu`` puts that FMU in the Python
    controller's place (``feedthrough=False``: its outputs read after doStep, as libcosim does).
    """
    from importlib import resources

    from cosim.scenario.assemble import assemble
    from cosim.scenario.load import parse_scenario

    text = (resources.files("slungload") / "default_scenario.yaml").read_text()
    if log_rate is not None:
        text = text.replace("logging: {rate: 50}", f"logging: {{rate: {log_rate:g}}}")
    if backend is not None:
        text = text.replace("preset: sim-fl}", f"preset: sim-fl, backend: {backend}}}")
    blocks = ""
    if controller_fmu is not None:
        ft = "" if feedthrough else ", feedthrough: false"
        blocks = f"blocks: {{controller: {{fmu: '{controller_fmu}'{ft}}}}}"
    if remove or blocks:
        text += f"system: {{remove: [{', '.join(remove)}]{', ' if blocks else ''}{blocks}}}\n"
    return assemble(parse_scenario(text, "default_scenario.yaml")).master


def _run_us(m: Master, n: int) -> float:
    """us per macro step of ``m.run(n)`` on :data:`CLOCK`, the loop only: from the progress call at
    step 0 (after the set-up) to the last one."""
    marks: list[tuple[int, float]] = []
    m.run(n_steps=n, progress=lambda k, _n: marks.append((k, CLOCK[0]())))
    (k0, t0), (k1, t1) = marks[0], marks[-1]
    return (t1 - t0) / (k1 - k0) * 1e6


def bench_default_system(
    n: int,
    remove: tuple[str, ...] = (),
    backend: str | None = None,
    controller_fmu: Path | None = None,
    feedthrough: bool = True,
    check: bool = True,
    mcap_rate: float | None = None,
    native_steps: bool = True,
    native_blocks: bool = True,
    record_rate: float | None = None,
) -> float:
    """us per macro step of the built-in default scenario's system: no log file, or an MCAP log
    at ``mcap_rate`` Hz (the listener ``slungload run`` attaches); NaN/inf checks on or off;
    the controller's variants as in :func:`_default_master`; ``native_steps=False``: one C call
    per phase per step (the per-step loop), ``native_blocks=False`` too: the law called from
    Python (the loop before native blocks); ``record_rate``: the in-memory record's rate (Hz,
    default the scenario's 50 Hz)."""
    m = _default_master(
        remove, mcap_rate if mcap_rate is not None else record_rate, backend, controller_fmu, feedthrough
    )
    m.check_finite = check
    m.native_steps = native_steps
    m.native_blocks = native_blocks
    with tempfile.TemporaryDirectory() as tmp:
        if mcap_rate is not None:
            from cosim.observe.mcaplog import McapLogger

            m.listeners.append(McapLogger(Path(tmp) / "run.mcap", m.names))
        return _run_us(m, n)


def bench_pd_law(n: int) -> float:
    """The PD block's ``step`` alone, called with its inputs as the block passes them (us per call)."""
    pd = PD("controller", H)
    inputs = {"q": np.linspace(0.1, 0.7, 7), "qd": np.linspace(-0.3, 0.3, 7)}
    step = pd.step
    t = CLOCK[0]()
    for k in range(n):
        step(k * H, inputs)
    return (CLOCK[0]() - t) / n * 1e6


def bench_default_law(n: int) -> float:
    """The default controller's law alone (``law.step`` at a state of the default run, us per call)."""
    m = _default_master()
    law = m.system.blocks["controller"].law
    q = np.array([0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15])
    qd = np.zeros(7)
    step = law.step
    t = CLOCK[0]()
    for k in range(n):
        step(k * H, q, qd, H)
    return (CLOCK[0]() - t) / n * 1e6


def bench_default_blocks(n: int) -> dict[str, float]:
    """Each FMU of the default system on its own, us per step, its inputs held at their values
    1 s into the default run: its read and step through the compiled loop (one C call each), or,
    on a master without it, its read and step methods."""
    try:
        from cosim.fmi.group import FmuGroup, library

        lib = library()
    except ImportError:  # a master before the compiled loop
        lib = None
    m = _default_master()
    m.signals[:] = m.run(n_steps=1000).values[-1]  # the inputs held where the default run is at 1 s
    blocks = [m.system.blocks[name] for name in m.order]
    out = {}
    try:
        for b in blocks:
            b.setup(0.0)
        for b in blocks:
            if not b.is_fmu:
                continue
            slot = b.native_slot() if lib is not None else None
            t = CLOCK[0]()
            if slot is not None:
                grp = FmuGroup(lib, [(0, slot)], m.signals, [m.in_slots[b.name]], [H])
                read_c, advance_c = grp.read, grp.advance
                t = CLOCK[0]()
                for k in range(n):
                    read_c(0, False, k * H)
                    advance_c(0, k * H)
            else:
                for k in range(n):
                    b.read_state_outputs(k * H)
                    b.advance(k * H, H)
            out[b.name] = (CLOCK[0]() - t) / n * 1e6
    finally:
        for b in blocks:
            b.close()
    return out


def bench_libcosim_all_fmu(n: int, tmp: str, controller_fmu: Path) -> float:
    """us per step of plant + actuator + controller FMUs in OSP libcosim (nan without libcosimpy)."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        return float("nan")
    from cosim.ssp.export import export_ssp

    scen = Path(tmp) / "all_fmu.yaml"
    scen.write_text(f"""name: all_fmu
simulation: {{duration: {n * H}, step: {H}}}
initial_state: {{q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]}}
controller: {{name: composite, step: {H}, gains: {{preset: sim-fl}}}}
system: {{remove: [estimator], blocks: {{controller: {{fmu: '{controller_fmu}', feedthrough: false}}}}}}
""")
    ssp = export_ssp(scen, Path(tmp) / "all_fmu.ssp").path
    # libcosim connects no Boolean output (the actuator's saturated) to a Real input: drop it
    # (the composite law here has no integral action: it does not read the flag)
    with zipfile.ZipFile(ssp) as zf:
        items = {name: zf.read(name) for name in zf.namelist()}
    ssd = items["SystemStructure.ssd"].decode()
    items["SystemStructure.ssd"] = "\n".join(
        line for line in ssd.splitlines() if 'startConnector="saturated"' not in line
    ).encode()
    with zipfile.ZipFile(ssp, "w") as zf:
        for name, data in items.items():
            zf.writestr(name, data)
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp))
    t0 = CLOCK[0]()
    for _ in range(n):
        ex.step()
    return (CLOCK[0]() - t0) / n * 1e6


_BEFORE = """
import sys, time
from importlib import resources
from cosim.scenario.assemble import assemble
from cosim.scenario.load import parse_scenario
text = (resources.files("slungload") / "default_scenario.yaml").read_text()
best = []
for _ in range({repeat}):
    m = assemble(parse_scenario(text, "default_scenario.yaml")).master
    marks = []
    m.run(n_steps={n}, progress=lambda k, _n: marks.append((k, {clock}())))
    (k0, t0), (k1, t1) = marks[0], marks[-1]
    best.append((t1 - t0) / (k1 - k0) * 1e6)
print(min(best))
"""


def bench_before(tree: Path, n: int, repeat: int) -> float:
    """(b0): the full default system with another checkout's code (``--before``, e.g. main before
    this work), in a subprocess, best of ``repeat``; nan when it fails."""
    import os
    import subprocess
    import sys

    clock = "time.process_time" if CLOCK[0] is time.process_time else "time.perf_counter"
    env = {**os.environ, "PYTHONPATH": str(tree)}
    env.pop("SLUNGLOAD_BUILD_DIR", None)  # that tree's own build folder
    proc = subprocess.run(
        [sys.executable, "-c", _BEFORE.format(n=n, repeat=repeat, clock=clock)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    try:
        return float(proc.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        print(f"  (--before {tree} failed: {proc.stderr.strip()[-300:]})")
        return float("nan")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--clock",
        choices=("cpu", "wall"),
        default="cpu",
        help="cpu: this process's CPU time (what contention on a shared machine does not inflate)",
    )
    ap.add_argument(
        "--before",
        type=Path,
        default=None,
        help="another checkout (e.g. /work/main): its full default loop as (b0), in a subprocess",
    )
    args = ap.parse_args(argv)
    CLOCK[0] = time.process_time if args.clock == "cpu" else time.perf_counter
    fmu = build_fmu(FMUS[0])
    n = round(args.duration / H)
    _, n_in, n_out = bench_master(fmu, 10, False)
    variants = {
        "a": lambda: bench_simulate_fmu(fmu, n),
        "b": lambda: bench_fmpy_api(fmu, n),
        "c": lambda: bench_ctypes(fmu, n, n_in, n_out),
        "d": lambda: bench_master(fmu, n, False)[0],
        "d_step": lambda: bench_master(fmu, n, False, native_steps=False)[0],
        "e": lambda: bench_master(fmu, n, True)[0],
        "e_off": lambda: bench_master(fmu, n, True, False)[0],
        "pd": lambda: bench_pd_law(n),
        "f": lambda: bench_default_system(n),
        "f_off": lambda: bench_default_system(n, check=False),
        "f_log": lambda: bench_default_system(n, mcap_rate=50),
        "f_log1k": lambda: bench_default_system(n, mcap_rate=1000),
        "law": lambda: bench_default_law(n),
        "g": lambda: bench_default_system(n, ("estimator",)),
        "f_old": lambda: bench_default_system(n, native_steps=False, native_blocks=False),
        "f_step": lambda: bench_default_system(n, native_steps=False),
        "f_rec1k": lambda: bench_default_system(n, record_rate=1000),
        "g_old": lambda: bench_default_system(n, ("estimator",), native_steps=False, native_blocks=False),
        "parts": lambda: bench_default_blocks(n),
    }
    runs: dict[str, list] = {k: [] for k in variants}
    for _ in range(args.repeat):  # interleaved: each round runs every variant once (a noisy, shared machine)
        for key, fn in variants.items():
            runs[key].append(fn())
    part_runs = runs.pop("parts")
    parts = {name: min(r[name] for r in part_runs) for name in part_runs[0]}
    v = {k: min(x) for k, x in runs.items()}
    before = bench_before(args.before, n, args.repeat) if args.before is not None else None
    from slungload.export_controller import export_controller

    with tempfile.TemporaryDirectory() as tmp:
        from importlib import resources

        ctrl = export_controller(
            resources.files("slungload") / "default_scenario.yaml", Path(tmp) / "controller.fmu"
        ).path
        variants2 = [
            (bench_simulate_fmu, (fmu, n)),
            (bench_default_system, (n, ("estimator",), "c")),
            (bench_default_system, (n, ("estimator",), "python")),
            (bench_default_system, (n, ("estimator",), None, ctrl)),
            (bench_default_system, (n, ("estimator",), None, ctrl, False)),
            (bench_libcosim_all_fmu, (n, tmp, ctrl)),
        ]
        # interleaved (each repetition runs every variant once), best of the repetitions: on a
        # shared machine the load then disturbs the variants alike
        rounds = [[fn(*xs) for fn, xs in variants2] for _ in range(args.repeat)]
        a2, fc, fp, ff, fj, lc = (min(r[i] for r in rounds) for i in range(len(variants2)))
    a, d, e, f, g = v["a"], v["d"], v["e"], v["f"], v["g"]
    print(
        f"plant FMU, {args.duration:g} s at {H * 1e3:g} ms = {n} steps, best of {args.repeat} interleaved rounds, "
        f"{args.clock} us per step (ratio to (a)):"
    )

    def row(label: str, x: float, extra: str = "", ref: float | None = None) -> None:
        print(f"  {label:<56} {x:8.2f}  ({x / (ref or a):4.2f}){extra}")

    print(" issue 14's list:")
    row("(a) fmpy.simulate_fmu, plant alone", a)
    if before is not None:
        row(f"(b0) full default loop, code of {args.before}", before, f"   {1e3 / before:5.1f} x real time")
    row(
        "(b) today's full loop: a C call per phase, law from Python",
        v["f_old"],
        f"   {1e3 / v['f_old']:5.1f} x real time",
    )
    row("(c) the new full loop: 3 FMUs + native law, multi-step", f, f"   {1e3 / f:5.1f} x real time")
    row("(d) the new loop without the estimator", g, f"   {1e3 / g:5.1f} x real time; (d)/(c) {g / f:4.2f}")
    row("    the same, today's loop", v["g_old"])
    row("(e) plant + a user's Python PD block at 1 kHz", e)
    row("(f) all-FMU loop (plant, actuator, controller FMU): ours", fj, ref=a2)
    row("    the same in OSP libcosim", lc, ref=a2)
    print("  costs, us per step (differences of the above):")
    print(f"    the new loop in per-step calls (one per phase), - (c)    {v['f_step'] - f:8.2f}")
    print(f"    NaN/inf checks, (c) on - off                             {f - v['f_off']:8.2f}")
    print(f"    NaN/inf checks, (e) on - off                             {e - v['e_off']:8.2f}")
    print(f"    the record at 1 kHz instead of 50 Hz, (c)                {v['f_rec1k'] - f:8.2f}")
    print(f"    MCAP log at 50 Hz, (c) with - without                    {v['f_log'] - f:8.2f}")
    print(f"    MCAP log at 1 kHz, (c) with - without                    {v['f_log1k'] - f:8.2f}")
    print(" other figures:")
    row("fmpy API loop: setReal(3)+doStep+getReal(14)", v["b"])
    row(f"raw ctypes: set({n_in})+doStep+get({n_out}) batched", v["c"])
    row("cosim master, plant alone (3 inputs driven), multi-step", d)
    row("cosim master, plant alone, per-step calls", v["d_step"])
    print(f"    master overhead per FMU step (per-step - raw ctypes)     {v['d_step'] - v['c']:8.2f}")
    print(f"    Python PD block in the loop ((e) - plant alone per-step) {e - v['d_step']:8.2f}")
    print(f"      of which the PD law's own step                         {v['pd']:8.2f}")
    print(f"      block overhead per call                                {e - v['d_step'] - v['pd']:8.2f}")
    print(f"    the default controller's law alone (law.step)            {v['law']:8.2f}")
    own = sum(parts.values())
    print(
        "    each FMU alone, inputs held at 1 s (approximate)          "
        + ", ".join(f"{k} {x:.2f}" for k, x in parts.items())
    )
    print(
        f"      those FMUs + the law, no master (ratio to (a))         {own + v['law']:8.2f}  ({(own + v['law']) / a:4.2f})"
    )
    print(f"    master and law share of (c): (c) - the FMUs alone        {f - own:8.2f}")
    print(f"  (a) again, interleaved with the following               {a2:8.2f}")
    print("  without the estimator, the controller as:")
    print(f"    composite law in C (backend c, the default)          {fc:8.2f}   ({fc / a2:5.2f} x (a))")
    print(f"    composite law in Python (backend python)             {fp:8.2f}   ({fp / a2:5.2f} x (a))")
    print(f"    the exported controller FMU (feedthrough)            {ff:8.2f}   ({ff / a2:5.2f} x (a))")
    print(f"    all-FMU loop, our master (controller after step)     {fj:8.2f}   ({fj / a2:5.2f} x (a))")
    print(f"    all-FMU loop, OSP libcosim                           {lc:8.2f}   ({lc / a2:5.2f} x (a))")


if __name__ == "__main__":
    main()
