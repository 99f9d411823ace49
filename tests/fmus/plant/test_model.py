"""The symbolic model's two forms of the velocity products agree (h and h_frames, the load IMU's
imu_load_acc and imu_load_acc_frames): the generated plant code evaluates the frames forms."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from fmus.plant import model


@pytest.mark.slow
def test_frames_forms_equal_the_differentiated_forms_at_random_states():
    # h and imu_load_acc differentiate each COM's velocity along q; the frames forms build the
    # same velocity products from the frames' angular velocities. Equal in exact arithmetic, so
    # they must agree to rounding at any state, acceleration, parameters and gravity.
    ex = model.derive()
    s = ex.symbols
    args = [*s.q, *s.qd, *s.qdd, *s.p, *s.g_eff]
    pairs = [(ex.h, ex.h_frames), (ex.imu_load_acc, ex.imu_load_acc_frames)]
    funcs = [[sp.lambdify(args, list(e), modules="math", cse=True) for e in pair] for pair in pairs]
    rng = np.random.default_rng(14)
    for _ in range(5):
        x = [
            *rng.uniform(-1.5, 1.5, 7),
            *rng.uniform(-3.0, 3.0, 7),
            *rng.uniform(-5.0, 5.0, 7),
            *rng.uniform(0.2, 1.5, 3),
            *rng.uniform(0.05, 0.5, 3),
            *rng.uniform(0.0, 0.5, 1),
            *rng.uniform(1.0, 5.0, 1),
            *rng.uniform(0.01, 0.1, 3),
            *rng.uniform(0.5, 2.0, 1),
            *rng.uniform(-2.0, 2.0, 2),
            -9.81,
        ]
        for f_old, f_new in funcs:
            a, b = np.array(f_old(*x)), np.array(f_new(*x))
            assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(a).max()), (x, a - b)
