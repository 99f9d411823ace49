"""Controller benchmark: microseconds per call of every law, and of its model evaluation alone.

Run: ``python benchmarks/bench_controllers.py``.  Best of 51 short runs (2000 calls each) in one
process, at a generic state (all joints 0.1 rad, 0.1 rad/s): on a shared machine other load
only adds time, and the best run is the one it disturbed least.  "model" is the one C call a
step makes (eq 3 at the composite's three states or the superposition's one, or the
operational-space terms); the rest of a call is Python.  The composite and superposition
laws run in C by default ("us/call": the whole law in one C call); "python" is the same law with
``backend="python"`` (the reference implementation: numpy around the C model call).
"block" is one call of the controller block the master makes per step (``LawBlock._call``:
the law's ``step`` and the block's own work), "block py" the same with the Python backend.
"""

from __future__ import annotations

import timeit

import numpy as np

from controllers import OperationalSpaceController, build_controller


def best_us(fn, number=2000, repeat=51):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def time_block(ctrl, q, qd):
    """us per call of the controller block (slungload.control.LawBlock) the master calls per step."""
    from slungload.control import LawBlock

    block = LawBlock("controller", 1e-3, ctrl)
    u = np.full(len(block.inputs), np.nan)
    block.bind(u, np.zeros(len(block.outputs)))
    block._in_view["q"][:] = q
    block._in_view["qd"][:] = qd
    return best_us(lambda: block._call(0.0))


def time_controller(ctrl, q, qd):
    """(us per call, us of its model evaluation; nan when it has none)."""
    if ctrl.stateful:
        total = best_us(lambda: ctrl.step(0.0, q, qd, 1e-3))
    else:
        total = best_us(lambda: ctrl(0.0, q, qd))
    if isinstance(ctrl, OperationalSpaceController):
        model = best_us(lambda: ctrl.model.osc(q, qd))
    elif hasattr(ctrl, "_eval"):  # the three-time-scale laws
        model = best_us(lambda: ctrl._eval(q, qd))
    else:
        model = float("nan")
    return total, model


#: The benchmarked controllers: name -> (preset, law).
_ARGS = {
    "CA, slow FL (eqs 13, 15-17)": ("sim-fl", None),
    "CA, slow PD (eqs 14-17)": ("sim-pd", None),
    "SA, slow FL (eqs 18, 20)": ("sim-fl", "superposition"),
    "SA, slow PD (eqs 19, 18b-c, 20)": ("sim-pd", "superposition"),
    "CA, slow PD + integral, step()": ("sim-pd-integral", None),
    "OSC (eqs 21-25)": ("crane-osc", None),
    "LQR (u = -K x)": ("lqr", None),
}


def main():
    q, qd = np.full(7, 0.1), np.full(7, 0.1)
    cases = [(name, build_controller(pre, law=law)) for name, (pre, law) in _ARGS.items()]
    rows = []
    for name, ctrl in cases:
        pre, law = _ARGS[name]
        p = build_controller(pre, law=law, backend="python")  # the Python reference backend
        total, model = time_controller(ctrl, q, qd)
        py = time_controller(p, q, qd)[0]
        rows.append((name, total, py, model, time_block(ctrl, q, qd), time_block(p, q, qd)))
    width = max(len(r[0]) for r in rows)
    print(f"{'controller':<{width}}  {'us/call':>8}  {'python':>8}  {'model':>8}  {'block':>8}  {'block py':>8}")
    for name, total, py, model, blk, blk_py in rows:
        m = "-" if np.isnan(model) else f"{model:8.2f}"
        print(f"{name:<{width}}  {total:8.2f}  {py:8.2f}  {m:>8}  {blk:8.2f}  {blk_py:8.2f}")


if __name__ == "__main__":
    main()
