"""Signal blocks: the shuttle profile is self-consistent and returns home."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.errors import ScenarioError
from cosim.scenario.signals import make_block
from slungload.signals import Shuttle


@pytest.mark.parametrize("v_max", [0.5, 5.0], ids=["trapezoid", "triangle"])
def test_shuttle_velocity_and_position_integrate_the_acceleration(v_max):
    b = Shuttle("s", 1e-3, distance=2.0, v_max=v_max, a_max=0.8, dwell=1.0, cycles=2, start=0.5)
    t = np.arange(0.0, 2 * 2 * (b.t_move + b.dwell) + 2.0, 1e-4)
    s, v, a = np.array([b.profile(x) for x in t]).T
    np.testing.assert_allclose(np.cumsum(a) * 1e-4, v, atol=2e-3)
    np.testing.assert_allclose(np.cumsum(v) * 1e-4, s, atol=2e-3)
    assert s.max() == pytest.approx(2.0, abs=1e-9) and abs(s[-1]) < 1e-12
    assert np.abs(v).max() <= v_max + 1e-12 and np.abs(a).max() == pytest.approx(0.8)


def test_shuttle_options_are_checked():
    with pytest.raises(ScenarioError, match="shuttle needs"):
        make_block("shuttle", "s", 0.01, {"distance": -1.0, "v_max": 1.0, "a_max": 1.0})
