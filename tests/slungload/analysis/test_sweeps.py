"""Fig 15 and the other robustness sweeps: the plant changes, the controller's model does not."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import build_controller
from slungload.analysis.sweeps import closed_loop_sweep, largest_stable, open_loop_sweep, wind_sweep

LOADS = [0.14, 1.4, 14.0, 40.0, 60.0, 100.0, 150.0]


@pytest.fixture(scope="module")
def load_sweeps():
    return {
        law: closed_loop_sweep(build_controller("sim-fl", law=law), "m_load", LOADS, n_eig=8)
        for law in ("composite", "superposition")
    }


def test_fig15_loads_of_the_paper_are_stable(load_sweeps):
    """Fig 14/15: 0.14, 1.4 and 14 kg on the nominal 1.4 kg controller: all eigenvalues in the
    left half-plane, the dominant pair barely moving (-0.362, -0.337, -0.339 for CA)."""
    pts = {p["value"]: p for p in load_sweeps["composite"]["points"]}
    assert [round(pts[m]["max_re"], 3) for m in (0.14, 1.4, 14.0)] == [-0.362, -0.337, -0.339]
    for law in load_sweeps.values():
        assert all(p["max_re"] < 0 for p in law["points"] if p["value"] <= 40)


def test_largest_stable_load_composite_and_superposition(load_sweeps):
    """Our figures: CA (eqs 13-17) loses stability at 77.45 kg, SA (eqs 18-20) at 120.8 kg;
    the mode that crosses is the fast one (platform swing q4/q5 with the load), near 95 and
    118 rad/s: the paper's "high-frequency oscillations" past 40 kg."""
    ca, sa = (load_sweeps[k]["largest_stable"] for k in ("composite", "superposition"))
    assert ca["limit"] == pytest.approx(77.45, abs=0.05)
    assert sa["limit"] == pytest.approx(120.85, abs=0.05)
    for lim, w in ((ca, 95.19), (sa, 117.75)):
        assert lim["crossing_mode"]["class"] == "fast"
        assert lim["crossing_mode"]["omega_rad_s"] == pytest.approx(w, abs=0.05)
        assert abs(lim["crossing_mode"]["re"]) < 1e-2


def test_heavy_hook_pushes_the_loop_towards_the_axis_but_not_across():
    s = closed_loop_sweep(build_controller("sim-fl"), "m_hook", [0.0, 1.0, 10.0, 100.0])
    re = [p["max_re"] for p in s["points"]]
    assert np.all(np.diff(re) > 0) and re[-1] < 0
    assert s["largest_stable"]["stable_to_end"]


def test_wind_is_limited_by_the_motors_not_by_stability():
    """Fig 9 (the same wind on x and y of the platform): the equilibrium wrench cancels the
    wind (3.8 N -> u = -3.78 N: the platform leans a little), stability is unchanged to
    100 N, but six 20 N motors hold at most 25.4 N on both axes at once."""
    s = wind_sweep(build_controller("sim-fl"), [0.0, 3.8, 7.9, 20.0, 50.0, 100.0])
    p = {x["value"]: x for x in s["points"]}
    assert p[3.8]["u"][0] == pytest.approx(-3.78, abs=0.01)
    assert s["largest_stable"]["stable_to_end"]
    assert s["largest_realizable"]["limit"] == pytest.approx(25.43, abs=0.01)
    assert p[20.0]["wrench_margin_N"] > 0 > p[50.0]["wrench_margin_N"]


def test_integral_action_removes_the_offset_under_wind():
    """Eq 36: with K_is the slow joints return to zero under a constant wind (Fig 11b)."""
    s = wind_sweep(build_controller("sim-pd-integral"), [7.9])
    pt = s["points"][0]
    np.testing.assert_allclose(pt["q_rad"][:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(pt["u"][:2], [-7.9, -7.9], atol=1e-9)


def test_open_loop_sweep_records_modes_and_separation():
    s = open_loop_sweep("L3", [0.25, 0.75, 3.0])
    med = [min(m["omega_rad_s"] for m in p["modes"] if m["class"] == "medium-fast") for p in s["points"]]
    assert np.all(np.diff(med) < 0)  # a longer load cable: a slower load (II.A)
    assert len(s["points"][0]["separation"]["ordered_ratios"]) == 2


def test_largest_stable_bisects_the_crossing():
    lim = largest_stable(lambda v: v - 2.5, [1.0, 2.0, 3.0, 4.0], rtol=1e-9)
    assert lim["limit"] == pytest.approx(2.5, rel=1e-8) and lim["bracket"] == [2.0, 3.0]
    assert largest_stable(lambda v: 1.0, [1.0])["limit"] is None
    assert largest_stable(lambda v: -1.0, [1.0, 2.0])["stable_to_end"]
