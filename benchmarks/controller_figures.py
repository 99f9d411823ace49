"""Closed-loop figures of the controllers on Table I's scenarios: the table of docs/findings.md.

Run: ``python benchmarks/controller_figures.py`` (about two minutes).  The plant is the twin
(RK4 at 1 kHz, the wrench held over each step), the actuators the actuator FMU's exact
allocation (``fmus/actuator/allocation.c``) with 20 N motors; 20 s per run.  Response time:
``|q|`` stays within 1 % of its largest value; overshoot: the largest ``|q|`` after the first
zero crossing (both as cosim's KPIs); energy: eq 34 with eq 9 clamped at its 12.96 N peak, as
the actuator FMU computes it.  Prints a markdown table.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controllers import build_controller  # noqa: E402
from controllers.presets import TABLE_I  # noqa: E402
from cosim.observe.kpi import overshoot  # noqa: E402
from fmus.actuator import alloc_ctypes  # noqa: E402
from fmus.plant.twin import PlantTwin  # noqa: E402
from slungload.analysis.prediction import simulate_zoh  # noqa: E402
from tests.controllers.loop import Allocator, settling_time  # noqa: E402

#: Table II of the paper: (response times q6, q7; peaks q6, q7; energy).
PAPER = {
    ("CA-FL", "S1"): "7.44, 9.69; 0.047, 0.043; 21870",
    ("SA-FL", "S1"): "7.49, 9.69; 0.045, 0.043; 20640",
    ("CA-FL", "S2"): "8.84, 11.39; 0.107, 0.086; 31560",
    ("SA-FL", "S2"): "8.84, 11.40; 0.099, 0.092; 29610",
    ("CA-PD", "S2"): "11.43, 12.98; 0.069, 0.076; 29060",
    ("SA-PD", "S2"): "11.40, 12.93; 0.069, 0.076; 29470",
}
CASES = [
    ("CA-FL", "sim-fl", "composite"),
    ("SA-FL", "sim-fl", "superposition"),
    ("CA-PD", "sim-pd", "composite"),
    ("SA-PD", "sim-pd", "superposition"),
    ("LQR", "lqr", "lqr"),
]


def main():
    plant = PlantTwin(backend="c")
    with tempfile.TemporaryDirectory() as tmp:
        lib = alloc_ctypes.build(tmp)
        print(
            "| run | response time q6, q7 (s) | overshoot q6, q7 (rad) | eq 34 energy | "
            "peak motor force (N) | \\|u(0)\\| commanded (N) | paper: times, peaks, energy |"
        )
        print("|---|---|---|---|---|---|---|")
        for label, preset, law in CASES:
            for sc, q0 in (("S1", TABLE_I["scenario-1"]), ("S2", TABLE_I["scenario-2"])):
                run = simulate_zoh(plant, build_controller(preset, law=law), q0, T=20.0, actuator=Allocator(lib))
                rt = [settling_time(run, j) for j in (5, 6)]
                os_ = [overshoot(run.X[:, j]) for j in (5, 6)]
                print(
                    f"| {sc} {label} | {rt[0]:.2f}, {rt[1]:.2f} | {os_[0]:.3f}, {os_[1]:.3f} | "
                    f"{run.energy:.0f} | {run.F.max():.2f} | "
                    f"{np.linalg.norm(run.u_cmd[0]):.0f} | {PAPER.get((label, sc), '-')} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
