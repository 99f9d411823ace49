"""The realizable-wrench polytope agrees with a bounded least-squares allocation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from controllers.actuation import (
    MOTOR_FORCE_MAX,
    PLANAR_ALLOCATION,
    max_wrench_box,
    wrench_margin,
    wrench_polytope,
)

SEED = 20261218


def _realizable(u, A=PLANAR_ALLOCATION, f_max=MOTOR_FORCE_MAX):
    hi = np.broadcast_to(np.asarray(f_max, float), (A.shape[1],))
    res = lsq_linear(A, u, bounds=(np.zeros_like(hi), np.maximum(hi, 1e-12)), method="bvls", tol=1e-14)
    return np.abs(A @ res.x - u).max() < 1e-7


@pytest.mark.parametrize(
    "f_max",
    [MOTOR_FORCE_MAX, 9.0, (20, 0, 20, 20, 20, 0), (0, 20, 0, 20, 20, 20)],
    ids=["20N", "9N", "motors-2-6-failed", "motors-1-3-failed"],
)
def test_polytope_membership_matches_allocation(f_max):
    H, h = wrench_polytope(f_max=f_max)
    rng = np.random.default_rng(SEED)
    scale = np.array([40.0, 35.0, 20.0]) * np.max(f_max) / MOTOR_FORCE_MAX
    for u in rng.uniform(-1, 1, (300, 3)) * scale:
        m = wrench_margin(u, H, h)
        if abs(m) > 1e-6:  # not on the boundary
            assert (m > 0) == _realizable(u, f_max=f_max), (u, m)


def test_extreme_wrenches():
    H, h = wrench_polytope()
    for u, inside in [
        ((40, 0, 0), True),
        ((-40, 0, 0), True),
        ((0, 34.4, 0), True),
        ((0, 34.5, 0), False),
        ((0, 0, 24), True),
        ((0, 0, 24.1), False),
        ((40.1, 0, 0), False),
    ]:
        assert (wrench_margin(u, H, h) >= -1e-9) == inside, u


def test_motors_1_and_2_failed_lose_positive_fx():
    """V.E: with motors 1 and 2 failed the platform cannot push along +x."""
    H, h = wrench_polytope(f_max=(0, 0, 20, 20, 20, 20))
    assert wrench_margin((0.1, 0, 0), H, h) < 0 and wrench_margin((-10, 0, 0), H, h) > 0


def test_max_box_corners_are_realizable():
    H, h = wrench_polytope()
    b = max_wrench_box(H, h)
    assert np.all(b > 0)
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sz in (-1, 1):
                assert wrench_margin(b * (sx, sy, sz), H, h) >= -1e-9
