"""The warm-started allocation (alloc_solve_warm) against the cold solver, and eq 9 with the peak given.

The warm start only changes how the unique solution is found: at every step of every sequence
it must give the cold solver's thrusts to 1e-12 N, the same saturated flag and return code, and
a bound state that describes the thrusts it returned.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.actuator import alloc_ctypes as ac

ATOL = 1e-12  # N: warm vs cold thrusts
KINDS = ("planar6", "omni8")


def config(lib, kind, F_max, mode=ac.MODE_WEIGHTED):
    return getattr(lib, kind)(F_max, mode)


def full(kind, u3):
    """The solver's wrench from [F_x, F_y, tau_z] (omni8: held rows 0)."""
    return np.asarray(u3, dtype=float) if kind == "planar6" else np.array([u3[0], u3[1], 0, 0, 0, u3[2]])


def unknown(n):
    return np.full(n, ac.STATE_UNKNOWN, dtype=np.int32)


def expected_state(F, F_max):
    return np.where(F <= 0.0, -1, np.where(F >= F_max, 1, 0)).astype(np.int32)


def run_sequence(lib, cfg, kind, U, OK):
    """Warm and cold along one sequence; asserts their agreement at every step.

    Returns (fraction of steps the warm start verified, number of steps whose bound state
    differs from the previous step's)."""
    state = unknown(cfg.n_motor)
    warm_steps = changes = 0
    prev = None
    for u3, ok in zip(U, OK):
        u = full(kind, u3)
        rc_w, F_w, ur_w, sat_w, warm = lib.solve_warm(cfg, u, state, ok)
        rc_c, F_c, ur_c, sat_c, _ = lib.solve(cfg, u, ok)
        assert rc_w == rc_c == ac.OK
        assert sat_w == sat_c, (u, ok)
        np.testing.assert_allclose(F_w, F_c, rtol=0, atol=ATOL)
        np.testing.assert_allclose(ur_w, cfg.matrix @ F_w, rtol=0, atol=1e-12)
        assert np.all(F_w[np.asarray(ok) == 0] == 0.0)
        assert np.all((F_w >= 0.0) & (F_w <= cfg.F_max))
        np.testing.assert_array_equal(state, expected_state(F_w, cfg.F_max))
        warm_steps += warm
        if prev is not None and not np.array_equal(prev, state):
            changes += 1
        prev = state.copy()
    return warm_steps / len(U), changes


def random_walk(rng, n_steps, F_max, scale):
    """Commands of a closed loop at 1 ms: a smooth random walk with a few jumps."""
    U = np.zeros((n_steps, 3))
    u = rng.normal(size=3) * [1, 1, 0.4] * scale
    for k in range(n_steps):
        if rng.random() < 0.01:
            u = rng.normal(size=3) * [1, 1, 0.4] * scale
        u = u + rng.normal(size=3) * [1, 1, 0.4] * 0.01 * F_max
        U[k] = u
    return U


@pytest.mark.parametrize("F_max", (9.0, 20.0, 60.0))
@pytest.mark.parametrize("kind", KINDS)
def test_slowly_varying_commands_warm_equals_cold(alloc_lib, kind, F_max):
    """Random walks through attainable and saturated commands with failure masks changing every
    400 steps: warm equals cold at every step, the warm start verifies on >= 90 % of the steps
    and the bound state changes along the way (the sets are exercised, not one fixed set)."""
    rng = np.random.default_rng(int(F_max) + 7 * len(kind))
    cfg = config(alloc_lib, kind, F_max)
    n = cfg.n_motor
    U = random_walk(rng, 2000, F_max, 1.5 * F_max)
    OK = np.ones((len(U), n), dtype=int)
    for k0 in range(400, len(U), 800):
        OK[k0 : k0 + 400, rng.choice(n, int(rng.integers(1, 3)), replace=False)] = 0
    warm, changes = run_sequence(alloc_lib, cfg, kind, U, OK)
    assert warm >= 0.9
    assert changes >= 20


@pytest.mark.parametrize("kind", KINDS)
def test_active_set_changing_every_step(alloc_lib, kind):
    """A saturating command turning by 2.4 rad per step and alternating with an attainable
    one: the bound state changes at every step, and warm still equals cold."""
    cfg = config(alloc_lib, kind, 20.0)
    k = np.arange(300)
    big = np.column_stack([80 * np.cos(2.4 * k), 80 * np.sin(2.4 * k), 3 * np.cos(1.1 * k)])
    small = np.column_stack([8 * np.cos(0.7 * k), 6 * np.sin(1.3 * k), 0.5 * np.sin(0.3 * k)])
    U = np.where((k % 2 == 0)[:, None], big, small)
    OK = np.ones((len(U), cfg.n_motor), dtype=int)
    _, changes = run_sequence(alloc_lib, cfg, kind, U, OK)
    assert changes >= len(U) - 5


def test_failed_motors_and_lost_span(alloc_lib):
    """Fig 12 (motors 2 and 6 failed: the rest still span) and motors 1 and 2 failed (no +F_x
    at all: every +F_x command is infeasible, the fallback is the closest wrench), all motors
    failed, and a failure switched on mid-sequence: warm equals cold, failed motors give 0."""
    cfg = config(alloc_lib, "planar6", 20.0)
    rng = np.random.default_rng(12)
    U = random_walk(rng, 600, 20.0, 25.0)
    U[200:400, 0] = np.abs(U[200:400, 0]) + 1.0  # +F_x while motors 1, 2 are out
    OK = np.ones((600, 6), dtype=int)
    OK[100:200, [1, 5]] = 0
    OK[200:400, [0, 1]] = 0
    OK[400:450, :] = 0
    run_sequence(alloc_lib, cfg, "planar6", U, OK)
    state = unknown(6)
    rc, F, _, sat, _ = alloc_lib.solve_warm(cfg, [5.0, 0.0, 0.0], state, [0, 0, 1, 1, 1, 1])
    assert rc == ac.OK and sat == 1 and F[0] == F[1] == 0.0


@pytest.mark.parametrize("kind", KINDS)
def test_wrong_guesses_are_verified_not_trusted(alloc_lib, kind):
    """Every motor guessed free, every one at F_max, every one at 0, and random guesses: the
    answer is the cold solver's to 1e-12 N whatever the guess."""
    rng = np.random.default_rng(5)
    cfg = config(alloc_lib, kind, 20.0)
    n = cfg.n_motor
    guesses = [np.zeros(n), np.ones(n), -np.ones(n)] + [rng.integers(-1, 2, n) for _ in range(20)]
    for scale in (3.0, 15.0, 60.0):
        for _ in range(10):
            u = full(kind, rng.normal(size=3) * [1, 1, 0.4] * scale)
            rc_c, F_c, _, sat_c, _ = alloc_lib.solve(cfg, u)
            for g in guesses:
                state = np.asarray(g, dtype=np.int32).copy()
                rc, F, _, sat, _ = alloc_lib.solve_warm(cfg, u, state)
                assert rc == rc_c == ac.OK and sat == sat_c
                np.testing.assert_allclose(F, F_c, rtol=0, atol=ATOL)


@pytest.mark.parametrize("kind", KINDS)
def test_no_guess_and_direction_mode_are_the_cold_solver_bit_for_bit(alloc_lib, kind):
    """Without a guess (ALLOC_STATE_UNKNOWN) and in mode 1 the cold solver runs: the same bits,
    warm = 0; the returned state is the guess for the next call."""
    rng = np.random.default_rng(9)
    for mode in (ac.MODE_WEIGHTED, ac.MODE_DIRECTION):
        cfg = config(alloc_lib, kind, 20.0, mode)
        state = unknown(cfg.n_motor)
        for _ in range(30):
            u = full(kind, rng.normal(size=3) * [1, 1, 0.4] * 20.0)
            if mode == ac.MODE_WEIGHTED:
                state[:] = ac.STATE_UNKNOWN
            rc, F, ur, sat, warm = alloc_lib.solve_warm(cfg, u, state)
            rc_c, F_c, ur_c, sat_c, _ = alloc_lib.solve(cfg, u)
            assert (rc, sat, warm) == (rc_c, sat_c, 0)
            np.testing.assert_array_equal(F, F_c)
            np.testing.assert_array_equal(ur, ur_c)
            np.testing.assert_array_equal(state, expected_state(F, 20.0))


def test_errors(alloc_lib):
    """A non-finite command: ALLOC_ERR_INPUT, the safe output F = 0, saturated, and no guess
    left for the next call; a bad configuration: ALLOC_ERR_ARG as alloc_solve."""
    cfg = config(alloc_lib, "planar6", 20.0)
    state = np.zeros(6, dtype=np.int32)
    rc, F, ur, sat, warm = alloc_lib.solve_warm(cfg, [math.nan, 0.0, 0.0], state)
    assert rc == ac.ERR_INPUT and sat == 1 and warm == 0
    assert np.all(F == 0.0) and np.all(ur == 0.0)
    assert np.all(state == ac.STATE_UNKNOWN)
    cfg.F_max = -1.0
    state = np.zeros(6, dtype=np.int32)
    assert alloc_lib.solve_warm(cfg, [1.0, 0.0, 0.0], state)[0] == ac.ERR_ARG
    with pytest.raises(ValueError, match="int32"):
        alloc_lib.solve_warm(cfg, [1.0, 0.0, 0.0], np.zeros(6))


@pytest.mark.parametrize(
    "poly",
    (
        (-0.05252, 1.399, -13.69, 107.2, 979.5),  # the paper's: F_peak 12.96
        (0.0, 0.0, 1.0, 2.0, 3.0),  # never stops rising
        (0.0, 0.0, -1.0, 4.0, 0.0),  # peak at 2
        (0.0, 0.0, 0.0, -1.0, 5.0),
    ),
)  # falls from 0: peak 0
def test_motor_omega_peak_is_motor_omega_bit_for_bit(alloc_lib, poly):
    """omega and the clamp flag equal motor_omega's exactly on a grid through the peak, above
    it, at 0, below 0 and NaN."""
    peak = alloc_lib.poly_peak(poly)
    grid = list(np.linspace(0.0, 40.0, 4001)) + [-1.0, -0.0, 0.0, math.nan]
    if math.isfinite(peak):
        grid += [peak, np.nextafter(peak, 0.0), np.nextafter(peak, math.inf)]
    for F in grid:
        w_ref, c_ref = alloc_lib.omega(poly, F)
        w, c = alloc_lib.omega_peak(poly, peak, F)
        assert c == c_ref, F
        assert w == w_ref or (math.isnan(w) and math.isnan(w_ref)), F


@pytest.mark.parametrize("kind", KINDS)
def test_unchanged_set_is_verified(alloc_lib, kind):
    """Given the bound state of its own solution (the saturated set unchanged since the last
    step), the warm start verifies on >= 99 % of attainable, saturated and failed-motor inputs,
    omni8 with two failures and five free motors for six rows included, and equals cold."""
    rng = np.random.default_rng(17)
    verified = total = 0
    for F_max in (9.0, 20.0, 60.0):
        cfg = config(alloc_lib, kind, F_max)
        A, n = cfg.matrix, cfg.n_motor
        for c in range(150):
            ok = np.ones(n, dtype=int)
            if c % 2:
                ok[rng.choice(n, int(rng.integers(1, 3)), replace=False)] = 0
            if c % 3 == 0:
                u = A @ (rng.uniform(0, F_max, n) * ok)  # attainable
            else:
                u = full(kind, rng.normal(size=3) * [1, 1, 0.4] * F_max * rng.uniform(0.1, 4))
            state = unknown(n)
            alloc_lib.solve_warm(cfg, u, state, ok)
            rc_c, F_c, _, sat_c, _ = alloc_lib.solve(cfg, u, ok)
            rc, F, _, sat, warm = alloc_lib.solve_warm(cfg, u, state, ok)
            assert rc == rc_c == ac.OK and sat == sat_c
            np.testing.assert_allclose(F, F_c, rtol=0, atol=ATOL)
            verified += warm
            total += 1
    assert verified >= 0.99 * total
