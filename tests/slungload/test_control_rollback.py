"""The controller block's rollback (slungload.control.LawBlock.save_state / restore_state, the coupling scheme iterate)."""

from __future__ import annotations

import numpy as np
import pytest

from slungload.control import make_law_block

STEP = 0.001
# integral action (K_is) so the law has state: the integrator, the command awaiting its anti-windup
GAINS = {"preset": "sim-fl", "K_is": [40.0, 40.0, 5.0]}


def _block(backend: str):
    b = make_law_block("composite", "controller", STEP, {**GAINS, "backend": backend}, {})
    u, y = np.zeros(len(b.inputs)), np.zeros(len(b.outputs))
    u[:] = [v for v in (b.start_values()[p] for p in b.inputs)]
    b.bind(u, y)
    b.setup(0.0)
    return b


def _inputs(rng: np.random.Generator, k: int) -> np.ndarray:
    """q, qd along a swing, the realized wrench clipped at 20 N (saturated every few steps) and its flag."""
    t = k * STEP
    q = 0.2 * np.sin(3.0 * t + np.arange(7)) + 0.01 * rng.standard_normal(7)
    qd = 0.6 * np.cos(3.0 * t + np.arange(7)) + 0.01 * rng.standard_normal(7)
    return np.concatenate((q, qd, np.zeros(3), [0.0]))


def _run(backend: str, rollback: bool, restore: bool = True, n: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """The wrench at each step and the integrator at the end; with ``rollback`` every step is
    first taken with other inputs, then (``restore``) rolled back and taken again."""
    rng = np.random.default_rng(7)
    b = _block(backend)
    out = np.empty((n, 3))
    for k in range(n):
        x = _inputs(rng, k)
        if k:
            x[14:17] = np.clip(out[k - 1], -20.0, 20.0)  # the actuators' realized wrench
            x[17] = float(np.any(np.abs(out[k - 1]) > 20.0))
        if rollback:
            b.save_state(k * STEP)
            b.u[:] = x + 0.05
            b._call(k * STEP)
            if restore:
                b.restore_state(k * STEP)
        b.u[:] = x
        b._call(k * STEP)
        out[k] = b.y
    return out, b.law.integral


@pytest.mark.parametrize("backend", ["c", "python"])
def test_a_rolled_back_step_is_bit_identical(backend):
    """Each step taken once with other inputs, rolled back and taken again gives the wrench and the
    integrator of the steps taken once, bit for bit (C: the arrays the native step points into are
    restored in place; Python: the law's arrays and its last command)."""
    plain, z_plain = _run(backend, rollback=False)
    rolled, z_rolled = _run(backend, rollback=True)
    assert np.array_equal(plain, rolled) and np.array_equal(z_plain, z_rolled)
    assert np.any(z_plain != 0.0)  # the integrator moved, so the comparison says something
    kept, z_kept = _run(backend, rollback=True, restore=False)  # without the restore the state is another
    assert not np.array_equal(z_kept, z_plain)


def test_the_block_can_save_its_state():
    assert _block("c").can_save_state()


def test_crane_two_way_runs_under_iterate_on_the_bond(tmp_path, fmus):
    """scenarios/crane_two_way.yaml under ``iterate`` on the bond's inputs (the controller block
    rolled back with the FMUs; it was refused before): it runs, and the bond's residual is round-off
    (measured 2.2e-16 J of 5.34 J over 20 s; here 0.3 s, the slew from 0.1 s)."""
    import json
    from pathlib import Path

    from cosim.run.runner import run_scenario
    from cosim.scenario.load import load_scenario

    sc = load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "crane_two_way.yaml")
    sc.data["simulation"].update(duration=0.3, coupling={"scheme": "iterate", "connections": "bonds"})
    sc.data["expect"], sc.data["events"] = [], [{"at": 0.1, "set": {"crane.slew_rate": 0.01}}]
    out = run_scenario(sc, tmp_path / "out")
    assert out.result.status == "ok" and out.result.coupling["coupled_inputs"] == 6
    tip = json.loads((tmp_path / "out" / "kpis.json").read_text())["bonds"]["tip"]
    assert abs(tip["residual_J"]) < 1e-12 * max(1.0, tip["exchanged_J"]) and tip["exchanged_J"] > 0
