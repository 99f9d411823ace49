"""Margins of the loops broken at the wrench."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controllers import build_controller
from slungload.analysis import exact_linearization
from slungload.analysis.closed_loop import linearize_controller, loop_transfer
from slungload.analysis.margins import loop_margins, mimo_margins, siso_margins


def test_siso_margins_of_a_textbook_loop():
    """L = 4 / (s (s + 2)): crossover sqrt(sqrt(20) - 2) = 1.572 rad/s, PM 51.83 deg, no GM."""
    m = siso_margins(control.ss(control.tf([4.0], [1.0, 2.0, 0.0])))
    wc = np.sqrt(np.sqrt(20.0) - 2.0)
    assert m["w_crossover_rad_s"] == pytest.approx(wc, rel=1e-6)
    assert m["pm_deg"] == pytest.approx(180 - 90 - np.degrees(np.arctan(wc / 2)), abs=1e-4)
    assert m["gm_upper"] == np.inf and m["gm_lower"] == 0.0
    assert m["delay_margin_s"] == pytest.approx(np.deg2rad(m["pm_deg"]) / wc, rel=1e-9)


@pytest.fixture(scope="module")
def loops(twin):
    P = exact_linearization(twin)
    K = linearize_controller(build_controller("sim-fl"))
    return P, K


def test_loop_at_a_time_margins_of_the_composite_controller(loops):
    """CA-FL: F_x and F_y alike by symmetry; crossover 850 rad/s (the paper's gains are high),
    PM 89.7 deg, a *lower* gain margin 0.0715 (-22.9 dB) at 25.3 rad/s (conditionally stable:
    the open loop has undamped poles), no upper one; tau_z: PM 82.9 deg at 20.2 rad/s."""
    P, K = loops
    m = loop_margins(P, K)["channels"]
    for key in ("pm_deg", "gm_lower", "w_crossover_rad_s", "disk_margin"):
        assert m["F_x"][key] == pytest.approx(m["F_y"][key], rel=1e-8)
    assert m["F_x"]["w_crossover_rad_s"] == pytest.approx(849.94, rel=1e-4)
    assert m["F_x"]["pm_deg"] == pytest.approx(89.666, abs=1e-2)
    assert m["F_x"]["gm_lower"] == pytest.approx(0.07149, rel=1e-3)
    assert m["F_x"]["gm_upper"] == np.inf
    assert m["tau_z"]["pm_deg"] == pytest.approx(82.929, abs=1e-2)
    for ch in m.values():
        assert ch["Ms"] < 1.01 and ch["disk_margin"] > 1.5


def test_the_zero_order_hold_costs_phase_omega_c_T_over_2(loops):
    P, K = loops
    m0 = siso_margins(loop_transfer(P, K, "F_x"))
    m1 = siso_margins(loop_transfer(P, K, "F_x"), delay=5e-4)
    lost = np.degrees(m0["w_crossover_rad_s"] * 5e-4)
    assert m0["pm_deg"] - m1["pm_deg"] == pytest.approx(lost, abs=0.1)
    assert 1.0 < m1["gm_upper"] < 10.0 and m1["Ms"] > 1.2


def test_mimo_disk_margin_is_below_the_loop_at_a_time_ones(loops):
    pytest.importorskip("slycot")
    P, K = loops
    mimo = mimo_margins(loop_transfer(P, K))
    siso = [siso_margins(loop_transfer(P, K, ch))["disk_margin"] for ch in ("F_x", "F_y", "tau_z")]
    assert 0 < mimo["disk_margin"] <= min(siso) + 1e-9
    assert mimo["disk_margin"] == pytest.approx(1.633, abs=1e-3)
    assert mimo["peak_input_sensitivity"] < 1.01
