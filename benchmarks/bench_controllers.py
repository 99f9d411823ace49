"""Controller benchmark: microseconds per call of every law, and of its model evaluation alone.

Run: ``python benchmarks/bench_controllers.py``.  Best of 51 short runs (2000 calls each) in one
process, at a generic state (all joints 0.1 rad, 0.1 rad/s): on a shared machine other load
only adds time, and the best run is the one it disturbed least.  "model" is the one C call a
step makes (eq 3 at the composite's three states or the superposition's one, or the
operational-space terms); the rest of a call is Python.
"""

from __future__ import annotations

import timeit

import numpy as np

from controllers import OperationalSpaceController, build_controller


def best_us(fn, number=2000, repeat=51):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def time_controller(ctrl, q, qd):
    """(us per call, us of its model evaluation; nan when it has none)."""
    if ctrl.stateful:
        total = best_us(lambda: ctrl.step(0.0, q, qd, 1e-3))
    else:
        total = best_us(lambda: ctrl(0.0, q, qd))
    if isinstance(ctrl, OperationalSpaceController):
        model = best_us(lambda: ctrl.model.osc(q, qd))
    elif hasattr(ctrl, "_eval"):                     # the three-time-scale laws
        model = best_us(lambda: ctrl._eval(q, qd))
    else:
        model = float("nan")
    return total, model


def main():
    q, qd = np.full(7, 0.1), np.full(7, 0.1)
    cases = [
        ("CA, slow FL (eqs 13, 15-17)", build_controller("sim-fl")),
        ("CA, slow PD (eqs 14-17)", build_controller("sim-pd")),
        ("SA, slow FL (eqs 18, 20)", build_controller("sim-fl", law="superposition")),
        ("SA, slow PD (eqs 19, 18b-c, 20)", build_controller("sim-pd", law="superposition")),
        ("CA, slow PD + integral, step()", build_controller("sim-pd-integral")),
        ("OSC (eqs 21-25)", build_controller("crane-osc")),
        ("LQR (u = -K x)", build_controller("lqr")),
    ]
    rows = [(name, *time_controller(ctrl, q, qd)) for name, ctrl in cases]
    width = max(len(r[0]) for r in rows)
    print(f"{'controller':<{width}}  {'us/call':>8}  {'model':>8}")
    for name, total, model in rows:
        m = "-" if np.isnan(model) else f"{model:8.2f}"
        print(f"{name:<{width}}  {total:8.2f}  {m:>8}")


if __name__ == "__main__":
    main()
