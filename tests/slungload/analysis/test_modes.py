"""Open-loop modes at rest: frequencies, classes by dominant joints, separation, warnings."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.plant.twin import PlantTwin
from slungload.analysis import exact_linearization
from slungload.analysis.modes import TimeScaleWarning, modes, q_indices, separation

#: The default plant at rest (README): the yaw at 0 and three degenerate swing pairs.
EXPECTED = [
    (0.0, "slow", "q3", "yaw"),
    (2.35986, "slow", "q1", "y"),
    (2.35986, "slow", "q2", "x"),
    (4.58141, "medium-fast", "q6", "y"),
    (4.58141, "medium-fast", "q7", "x"),
    (23.76898, "fast", "q4", "y"),
    (23.76898, "fast", "q5", "x"),
]


@pytest.fixture(scope="module")
def rest_modes_list(twin):
    return modes(exact_linearization(twin))


def test_mode_table_at_rest(rest_modes_list):
    got = [(round(m.omega_rad_s, 5), m.cls, m.dominant_joints[0], m.plane) for m in rest_modes_list]
    assert sorted(got, key=lambda r: (r[0], r[3])) == sorted(EXPECTED, key=lambda r: (r[0], r[3]))
    assert all(m.zeta == 0.0 for m in rest_modes_list if not m.neutral)
    yaw = rest_modes_list[0]
    assert yaw.neutral and yaw.multiplicity == 2 and np.isnan(yaw.zeta)


def test_participations_sum_to_one_and_shapes_are_normalized(rest_modes_list):
    for m in rest_modes_list:
        assert m.participation.sum() == pytest.approx(1.0)
        assert np.abs(m.shape).max() == pytest.approx(1.0)


def test_separation_at_rest_warns_slow_and_medium_too_close(rest_modes_list):
    """The paper's own diagnosis for the composite controller (V.B): 1.94 between slow and
    medium-fast; 5.19 between medium-fast and fast; 10.07 between slow and fast."""
    with pytest.warns(TimeScaleWarning, match="slow and medium-fast too close"):
        sep = separation(rest_modes_list)
    assert sep["ratios"]["medium-fast/slow"] == pytest.approx(1.94139, abs=1e-5)
    assert sep["ratios"]["fast/medium-fast"] == pytest.approx(5.18813, abs=1e-5)
    assert sep["ratios"]["fast/slow"] == pytest.approx(10.0722, abs=1e-4)
    assert len(sep["warnings"]) == 1


def test_a_long_first_cable_separates_slow_from_medium():
    """Paper II.A: increasing L1 increases the separation between slow and medium-fast."""
    ratios = []
    for L1 in (0.75, 2.0, 5.0, 10.0):
        sep = separation(modes(exact_linearization(PlantTwin({"L1": L1}))), warn=False)
        ratios.append(sep["ratios"]["medium-fast/slow"])
    assert np.all(np.diff(ratios) > 0) and ratios[-1] > 4.0


def test_a_heavy_hook_brings_the_fast_joints_down_to_the_others():
    """Section III.D: a heavy hook makes q_s and q_f comparable (the reason for the OSC)."""
    sep0 = separation(modes(exact_linearization(PlantTwin())), warn=False)
    assert not any("slow and fast" in w for w in sep0["warnings"])
    sep = separation(modes(exact_linearization(PlantTwin({"m_hook": 5.0}))), warn=False)
    assert any("slow and fast too close" in w for w in sep["warnings"])
    assert sep["ratios"]["fast/slow"] < 3.0 < sep0["ratios"]["fast/slow"]


def test_q_indices_accept_prefixed_labels():
    labels = ["ctrl_z[1]"] + [f"plant_q[{i}]" for i in range(1, 8)]
    assert q_indices(labels) == list(range(1, 8))
    with pytest.raises(ValueError, match="q\\[1\\]"):
        q_indices(["x"])
