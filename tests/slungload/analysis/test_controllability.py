"""PBH controllability: full with the three wrench channels, lost when one is dropped."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from slungload.analysis import exact_linearization
from slungload.analysis.controllability import pbh


@pytest.mark.parametrize("name", ["rest", "wind", "vc"])
def test_the_wrench_controls_every_mode(points, twin, name):
    """Our finding, against the paper's V.C statement: the 14-state linearization is fully
    controllable (PBH rank 14 at every eigenvalue; the smallest margin ~1e-5 of ||[A, B]||,
    at the fast pair, four orders above the 1e-9 tolerance)."""
    r = pbh(exact_linearization(twin, points[name]))
    assert r.controllable and r.stabilizable
    assert 1e-6 < r.margins.min() < 1e-4


def test_each_channel_alone_leaves_modes_uncontrollable(twin):
    """At rest the planes decouple: F_x reaches only the x-plane swings, F_y the y-plane,
    tau_z only the yaw; without tau_z the yaw integrator (double zero) is not stabilizable."""
    sys = exact_linearization(twin)
    A, B = sys.A, sys.B
    # independent eigenvectors lost: the yaw counts 1 (a Jordan block: q3 and qd3 both lost),
    # each of the 6 eigenvalues of a plane's swings 1
    expected_lost = {(0,): 7, (1,): 7, (2,): 12, (0, 1): 1, (0, 2): 6, (1, 2): 6}
    subsets = [c for k in (1, 2) for c in itertools.combinations(range(3), k)]
    for cols in subsets:
        r = pbh(A, B[:, list(cols)])
        assert r.n_uncontrollable == expected_lost[cols], cols
        assert not r.stabilizable  # the lost modes are undamped
    r = pbh(A, B[:, [0, 1]])
    assert [abs(c) < 1e-6 for c, _ in r.uncontrollable()] == [True]


def test_modal_gains_show_which_channel_reaches_the_yaw(twin):
    r = pbh(exact_linearization(twin))
    yaw = np.abs(r.eigenvalues) < 1e-6
    assert yaw.sum() == 2
    np.testing.assert_allclose(r.modal_gains[yaw][:, :2], 0.0, atol=1e-12)
    assert np.all(r.modal_gains[yaw][:, 2] > 0.9)
