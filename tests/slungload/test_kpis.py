"""The crane KPIs' cable angles against the plant model's own kinematics, and the run's headline."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.plant.twin import PlantTwin
from slungload.kpis import cable_angles_deg, headline


def test_cable_angles_agree_with_the_plant_models_positions():
    """Each cable's angle from the vertical, from the joint angles alone, against the angle of the
    segment between the model's own body positions (the twin's kinematics: suspension point, hook,
    platform, load) at 200 random configurations of up to 1.2 rad a joint: within 1e-9 deg
    (measured 2.8e-14 deg: rounding of the two computations)."""
    twin = PlantTwin(backend="python")
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.2, 1.2, (200, 7))
    got = cable_angles_deg(q)
    for i, qi in enumerate(q):
        k = twin.kinematics(qi, np.zeros(7))
        points = [np.zeros(3), k["p_joint2"], k["p_platform"], k["p_load"]]
        for name, (a, b) in zip(("hook", "platform", "load"), zip(points, points[1:])):
            d = b - a
            want = np.degrees(np.arctan2(np.hypot(d[0], d[1]), -d[2]))
            assert got[name][i] == pytest.approx(want, abs=1e-9), (name, i)


def test_a_headline_of_an_unsettled_unstable_run_says_so():
    k = {
        "stability": "unstable",
        "stability_fit": {"rate_1_s": 0.52},
        "response_time_s": {"q1": None, "q2": None},
        "peak_sway_deg": {"hook": 61.0, "platform": 12.0, "load": 88.0},
        "max_motor_force_N": 20.0,
        "saturated_fraction": 0.9,
        "energy_metric": None,
    }
    line = headline(k, "ok", 20.0)
    assert line.startswith("unstable (growth 0.52 1/s); no joint settled within 1 % but q1, q2 not by 20 s")
    assert "largest sway hook 61 deg, platform 12 deg, load 88 deg" in line and "saturated 90 % of steps" in line
    assert "energy" not in line
