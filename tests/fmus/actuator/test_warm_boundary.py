"""The warm start and the cold solver agree at the edge of the attainable set.

The warm start is documented (contract.py ``warm_start``; test_warm_start.py) to change only how
the unique solution is found: the cold solver's thrusts to 1e-12 N and the same saturated flag.
For a command within 1e-9 (relative) of the cold solver's saturation boundary, with the bound
state of the previous step (the command just inside), the warm start verifies an attaining
solution while the cold solver reports a saturated one 3e-8 N away (the warm thrusts attain
the command to 1e-15 with every thrust below F_max: the cold solver saturates early, within
its own tolerance). Found by review: the FMU's answer then depended on warm_start and on the
history. The warm start now leaves a command it attains with a free thrust within 1e-6 (relative)
of a bound to the cold solver (allocation.c, WARM_EDGE).
"""

from __future__ import annotations

import numpy as np
import pytest

from fmus.actuator import alloc_ctypes as ac

ATOL = 1e-12  # N, test_warm_start.py's warm-vs-cold tolerance
DIRECTIONS = (
    (1.1833381577194506, 0.4007157274756752, 0.4305080346398404),
    (0.6861510957861164, -0.6916526362235578, -0.5052029221712961),
)


def omni(u3):
    return np.array([u3[0], u3[1], 0.0, 0.0, 0.0, u3[2]])


def cold_boundary(lib, cfg, d):
    """The largest scale of d the cold solver attains and the smallest it saturates (bisection)."""
    lo, hi = 0.0, 1000.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if lib.solve(cfg, omni(d * mid))[3]:
            hi = mid
        else:
            lo = mid
    return lo, hi


@pytest.mark.parametrize("d", DIRECTIONS)
def test_warm_equals_cold_at_the_saturation_boundary(alloc_lib, d):
    cfg = alloc_lib.omni8(5.0, ac.MODE_WEIGHTED)
    d = np.asarray(d)
    lo, hi = cold_boundary(alloc_lib, cfg, d)
    state = np.full(cfg.n_motor, ac.STATE_UNKNOWN, dtype=np.int32)
    alloc_lib.solve_warm(cfg, omni(d * lo), state)  # the previous step: just inside
    for s in (hi, hi * (1 + 1e-9)):
        u = omni(d * s)
        _, F_c, _, sat_c, _ = alloc_lib.solve(cfg, u)
        _, F_w, _, sat_w, _ = alloc_lib.solve_warm(cfg, u, state)
        assert sat_w == sat_c, (s / hi, sat_w, sat_c)
        np.testing.assert_allclose(F_w, F_c, rtol=0, atol=ATOL)


def test_warm_equals_cold_at_the_boundary_in_random_directions(alloc_lib):
    """200 seeded random directions (the review's probe found mismatches in half of 3000): at
    the cold solver's boundary and 1e-9 beyond, from the state just inside, warm equals cold."""
    cfg = alloc_lib.omni8(5.0, ac.MODE_WEIGHTED)
    rng = np.random.default_rng(20261216)
    mismatches = 0
    for _ in range(200):
        d = rng.normal(size=3)
        lo, hi = cold_boundary(alloc_lib, cfg, d)
        state = np.full(cfg.n_motor, ac.STATE_UNKNOWN, dtype=np.int32)
        alloc_lib.solve_warm(cfg, omni(d * lo), state)
        for s in (hi, hi * (1 + 1e-9)):
            u = omni(d * s)
            _, F_c, _, sat_c, _ = alloc_lib.solve(cfg, u)
            _, F_w, _, sat_w, _ = alloc_lib.solve_warm(cfg, u, state)
            mismatches += int(sat_w != sat_c or np.max(np.abs(F_w - F_c)) > ATOL)
    assert mismatches == 0
