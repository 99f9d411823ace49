#!/usr/bin/env python3
"""Fig 12 of the paper with the actuator FMU alone: rotor failures at t = 2 s, by fmpy.simulate_fmu.

The planar6 FMU is driven by a stabilization-like wrench (a damped swing of a few newtons and a
small yaw torque, the same as tests/fmus/actuator/test_actuator_fmu.py) for 4 s at 1 ms; at
t = 2 s either motors 2 and 6 or motors 1 and 2 fail (``motor_ok`` from fmpy's input table).
Prints one line per case and writes ``fig12_actuator.png`` into ``--out``.

    python benchmarks/fig_actuator_failures.py [--out build/figures]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fmpy import simulate_fmu  # noqa: E402

from fmus.build import FMUS, build_fmu  # noqa: E402

H, T_END, T_FAIL = 1e-3, 4.0, 2.0


def command(t):
    decay = np.exp(-t / 1.5)
    return (6.0 * decay * np.sin(2.4 * t), 4.0 * decay * np.cos(2.4 * t + 0.3), 0.3 * decay * np.sin(4.6 * t))


def run(path, failed):
    t = np.round(np.arange(0.0, T_END + H / 2, H), 12)
    names = ["u_cmd[1]", "u_cmd[2]", "u_cmd[3]"] + [f"motor_ok[{m}]" for m in range(1, 7)]
    dtype = [("time", float)] + [(n, float) for n in names[:3]] + [(n, bool) for n in names[3:]]
    signals = np.zeros(len(t), dtype=dtype)
    signals["time"] = t
    for j, values in enumerate(command(t)):
        signals[names[j]] = values
    for m in range(1, 7):
        signals[f"motor_ok[{m}]"] = (t < T_FAIL - H / 2) | (m not in failed)
    out = (
        [f"u[{j}]" for j in (1, 2, 3)] + [f"F_motor[{i}]" for i in range(1, 7)] + ["saturated", "span_lost", "E_metric"]
    )
    return simulate_fmu(str(path), stop_time=T_END, step_size=H, output_interval=H, input=signals, output=out), signals


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("build/figures"))
    args = ap.parse_args()
    path = build_fmu(next(s for s in FMUS if s.name == "actuator_planar6"))
    cases = {failed: run(path, failed) for failed in ((2, 6), (1, 2))}
    for failed, (res, sig) in cases.items():
        after = res["time"] > T_FAIL + H / 2
        # the output at t_k comes from the command held over [t_k - h, t_k]
        cmd = np.stack([np.interp(res["time"] - H, sig["time"], sig[f"u_cmd[{j}]"]) for j in (1, 2, 3)], axis=1)[1:]
        real = np.stack([res[f"u[{j}]"] for j in (1, 2, 3)], axis=1)[1:]
        err = np.abs(real - cmd)[after[1:]].max()
        F = np.stack([res[f"F_motor[{i}]"] for i in range(1, 7)], axis=1)
        print(
            f"motors {failed} fail at t = {T_FAIL} s: max |u - u_cmd| after = {err:.2e}, "
            f"saturated steps after = {int(res['saturated'][after].sum())}/{int(after.sum())}, "
            f"span_lost = {bool(res['span_lost'][-1])}, max thrust before/after = "
            f"{F[~after].max():.2f}/{F[after].max():.2f} N, E_metric = "
            f"{res['E_metric'][-1]:.1f}"
        )
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no figure")
        return
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for col, (failed, (res, sig)) in enumerate(cases.items()):
        ax = axes[0, col]
        for j, name in enumerate(("F_x", "F_y", "tau_z")):
            ax.plot(sig["time"], sig[f"u_cmd[{j + 1}]"], "k:", lw=1)
            ax.plot(res["time"], res[f"u[{j + 1}]"], label=f"{name} realized")
        ax.set_title(
            f"motors {failed[0]} and {failed[1]} fail at {T_FAIL} s" + (" (span lost)" if res["span_lost"][-1] else "")
        )
        ax.set_ylabel("wrench [N, N m] (dotted: command)")
        ax.legend(fontsize=7)
        ax = axes[1, col]
        for i in range(1, 7):
            ax.plot(res["time"], res[f"F_motor[{i}]"], label=f"M{i}")
        ax.set_ylabel("motor thrust [N]")
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7, ncol=3)
        for a in axes[:, col]:
            a.axvline(T_FAIL, color="k", ls="--", lw=1)
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "fig12_actuator.png", dpi=110)
    print(f"wrote {args.out / 'fig12_actuator.png'}")


if __name__ == "__main__":
    main()
