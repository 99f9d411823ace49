"""Cost of the KPIs at every macro step: the tap (one ``take`` per step), the chunk work (spill
and log), and the KPIs computed at the end, on the default system's signals.

    python benchmarks/bench_kpi_taps.py [--steps 200000]

Prints CPU microseconds per macro step (this process's CPU time: the machine is shared) of (a) the tap feed alone, (b) feed + the recorder's chunk
work (spill write; with the MCAP log's full-rate channel), (c) the master loop of a trivial
system with and without a recorder, and the end-of-run KPI time for a 20 s run at 1 kHz.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim.blocks import FunctionBlock
from cosim.master import Master, Result
from cosim.observe.kpi import FullRateRecorder, compute_kpis
from cosim.observe.mcaplog import McapLogger
from cosim.observe.taps import Tap, feeder
from cosim.scenario.assemble import assemble
from cosim.scenario.load import Scenario
from cosim.system import System

#: CPU time of this process: the machine is shared, so wall-clock figures carry other jobs' load.
CLOCK = time.process_time


def _per_step(feed, sig, steps: int, repeats: int = 5) -> float:
    """CPU us per step of ``feed(t)`` in a loop, the cost of the same loop without it subtracted."""

    def loop(fn) -> float:
        best = float("inf")
        for _ in range(repeats):
            t0 = CLOCK()
            for k in range(steps):
                sig[0] = k
                fn(k * 1e-3)
            best = min(best, CLOCK() - t0)
        return best

    return 1e6 * (loop(feed) - loop(lambda t: None)) / steps


def _loop_us(with_recorder: bool, steps: int, repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        s = System([FunctionBlock("c", 1e-3, {}, {"y": 16}, lambda t, u: {})])
        m = Master(s, step=1e-3, log_every=0)
        if with_recorder:
            FullRateRecorder(m)
        t0 = CLOCK()
        m.run(n_steps=steps)
        best = min(best, CLOCK() - t0)
    return 1e6 * best / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000)
    args = ap.parse_args()
    n = args.steps
    tmp = Path(tempfile.mkdtemp())
    asm = assemble(
        Scenario({"name": "bench", "simulation": {"duration": 20.0}, "controller": {"name": "composite"}}, None)
    )
    master = asm.master
    sig = master.signals
    sig[:] = np.random.default_rng(0).normal(size=sig.size)

    tap = Tap(np.arange(15), lambda t, rows: None)
    print(f"signals of the default system: {sig.size}")
    print(f"(a) tap feed alone, 15 signals:                 {_per_step(feeder([tap], sig), sig, n):.3f} us/step")

    rec = FullRateRecorder(master, spill_dir=str(tmp))
    feed = feeder(master.taps, sig)
    print(f"    the crane KPI set's signals: {len(rec.names)}, chunk {rec.tap.t.size} rows")
    print(f"(b) feed + spill write:                         {_per_step(feed, sig, n):.3f} us/step")
    rec.close()
    master.taps.clear()

    log = McapLogger(tmp / "b.mcap", master.names)
    rec = FullRateRecorder(master, spill_dir=str(tmp))
    rec.sinks.append(log.full_rate_sink(rec.names))
    feed = feeder(master.taps, sig)
    print(f"    feed + spill write + MCAP full-rate channel: {_per_step(feed, sig, n):.3f} us/step")
    log.close()
    rec.close()
    master.taps.clear()

    loop = min(n, 100_000)
    bare, tapped = _loop_us(False, loop), _loop_us(True, loop)
    print(
        f"(c) master loop, one Python block, logging off: {bare:.3f} us/step; with the KPI recorder "
        f"(generic statistics of 16 outputs): {tapped:.3f} us/step (+{tapped - bare:.3f})"
    )

    steps = 20_001  # the default 20 s run at 1 kHz: the KPIs at the end, from the spill
    rec = FullRateRecorder(master, spill_dir=str(tmp))
    feed = feeder(master.taps, sig)
    t = np.arange(steps) * 1e-3
    rng = np.random.default_rng(1)
    for k in range(steps):
        sig[:] = 0.1 * np.exp(-0.2 * t[k]) * np.cos(2.7 * t[k] + np.arange(sig.size)) + 1e-4 * rng.normal(size=sig.size)
        feed(t[k])
    master._flush_taps()
    r = Result(master.names, np.empty(0), np.empty((0, sig.size)), outputs=master.outputs)
    t0 = CLOCK()
    compute_kpis(rec.finish(r))
    print(f"end of a 20 s run at 1 kHz: KPIs from the spill in {1e3 * (CLOCK() - t0):.1f} ms CPU")


if __name__ == "__main__":
    main()
