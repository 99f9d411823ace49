"""The saturation-aware law: the LQR inside the attainable wrenches, scaled into them outside, and its recoveries.

Closed-loop figures (the default system, 20 N motors, 20 s, the seed-20250 starts of
tests/slungload/test_kpis.py, on which CA-FL diverges in all five): measured stable in 5 of 5 with
peaks 0.31-0.44 rad on the swing joints q6, q7; the ``timescale`` priority diverges in 5 of 5.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import GainError, SaturationAwareController, build_controller
from controllers.actuation import wrench_polytope
from controllers.saturation import admit


@pytest.fixture(scope="module")
def law():
    return build_controller("saturation-aware")


@pytest.fixture(scope="module")
def lqr():
    return build_controller("lqr", backend="python")


def test_it_is_the_lqr_inside_the_attainable_set(law, lqr):
    """Near rest every scale is 1 and the command is the LQR's bit for bit: the linearization at rest,
    hence its eigenvalues (all below -0.8 1/s, the design's), are the LQR's."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        q, qd = rng.uniform(-0.01, 0.01, 7), rng.uniform(-0.01, 0.01, 7)
        u = law(0.0, q, qd)
        assert np.array_equal(u, lqr(0.0, q, qd)) and np.all(law.sigma == 1.0)
    assert law.design.eigenvalues.real.max() < -0.8
    np.testing.assert_array_equal(law.design.K, lqr.design.K)


@pytest.mark.parametrize("f_max", [10.0, 20.0, 60.0])
def test_outside_it_commands_the_lqr_direction_on_the_boundary(f_max):
    """From +-0.6 rad starts the LQR's command leaves the set; the law's has the same direction, and
    touches 98 % of a facet (to 1e-12 N relative)."""
    law = build_controller("saturation-aware", f_max=f_max)
    lqr = build_controller("lqr", f_max=f_max, backend="python")  # the same design: the limit moves rho
    H, h = wrench_polytope(f_max=f_max)
    rng = np.random.default_rng(11)
    outside = 0
    for _ in range(200):
        q, qd = rng.uniform(-0.6, 0.6, 7), rng.uniform(-1.0, 1.0, 7)
        u, v = law(0.0, q, qd), lqr(0.0, q, qd)
        assert np.all(H @ u <= 0.98 * h + 1e-12 * f_max)
        s = float(law.sigma[0])
        np.testing.assert_allclose(u, s * v, rtol=0, atol=1e-12 * np.abs(v).max())
        if s < 1.0:
            outside += 1
            assert np.max(H @ u - 0.98 * h) == pytest.approx(0.0, abs=1e-9 * f_max)
    assert outside > 20  # the case the law is for is exercised (36 of 200 at 60 N)


def test_admit_refuses_a_start_outside():
    H, h = wrench_polytope()
    assert admit(np.array([100.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), H, h) == 0.0
    assert admit(np.zeros(3), np.array([-10.0, 0.0, 0.0]), H, h) == 1.0


def test_the_timescale_priority_admits_fast_then_medium_then_slow():
    """From a swing of the platform and load the fast term alone leaves the set (74 N on F_x, F_y):
    it is scaled onto the boundary, then the others added as far as they fit."""
    law = SaturationAwareController(priority="timescale")
    q = np.array([0.0, 0.0, 0.0, 0.6, -0.6, 0.6, -0.6])
    u = law(0.0, q, np.zeros(7))
    assert 0.0 < law.sigma[0] < 1.0
    terms = law.terms(q, np.zeros(7))
    np.testing.assert_allclose(u, sum(s * v for s, v in zip(law.sigma, terms)), atol=1e-12)
    assert np.max(law.H @ (law.sigma[0] * terms[0]) - law.h) == pytest.approx(0.0, abs=1e-9)  # on the boundary
    assert np.all(law.H @ u <= law.h + 1e-9)  # the medium term (19 N back) moved it inside


def test_settings_are_checked_all_at_once():
    with pytest.raises(GainError) as e:
        SaturationAwareController(gains={"alpha": 0.8, "wrench_margin": 1.5, "K_p": 1}, priority="x", f_max=-1.0)
    assert len(e.value.problems) == 4
    assert "unknown saturation_aware setting 'K_p'" in str(e.value) and "wrench_margin must be in (0, 1]" in str(
        e.value
    )


def test_the_block_factory_and_entry_point():
    from cosim.plugins import entry_points
    from slungload.control import LawBlock, make_law_block

    assert entry_points("cosim.controllers")["saturation_aware"].value == "slungload.control:saturation_aware"
    block = make_law_block("saturation_aware", "controller", 0.001, {"f_max": 40.0}, {})
    assert isinstance(block, LawBlock) and isinstance(block.law, SaturationAwareController)
    assert block.native_block() is None  # called from Python
    np.testing.assert_allclose(block.law.h, 0.98 * wrench_polytope(f_max=40.0)[1])


def _run(tmp_path, q0, law: str, preset: str, extra: str = "") -> dict:
    from cosim.errors import CosimError
    from cosim.run.runner import run_scenario

    sc = tmp_path / "s.yaml"
    sc.write_text(
        "name: roa_20250\nsimulation: {duration: 20.0, step: 0.001}\nlogging: {rate: 50}\n"
        f"initial_state: {{q: [{', '.join(repr(float(x)) for x in q0)}]}}\n"
        f"controller: {{name: {law}, step: 0.001, gains: {{preset: {preset}{extra}}}}}\n"
    )
    try:
        return run_scenario(sc, tmp_path / "out").kpis
    except CosimError as exc:
        return exc.outcome.kpis  # type: ignore[attr-defined]


@pytest.mark.slow
@pytest.mark.parametrize("i", range(5))
def test_it_recovers_the_seed_20250_starts_that_ca_fl_does_not(i, tmp_path, build_dir):
    """CA-FL diverges from all five (tests/slungload/test_kpis.py); this law ends stable, its swing
    peaks (measured 0.31-0.45 rad) below 0.5 rad, no joint near pi."""
    q0 = np.random.default_rng(20250).uniform(-0.3, 0.3, (5, 7))[i]
    k = _run(tmp_path, q0, "saturation_aware", "saturation-aware")
    assert k["status"] == "ok" and k["stability"] == "stable" and k["stable"] is True
    assert k["divergence"] is None and max(k["peak_rad"].values()) < 0.5


@pytest.mark.slow
def test_the_timescale_priority_does_not_recover(tmp_path, build_dir):
    """Honest: admitting the slow term last starves the slow loop; from the first seed-20250 start
    the run diverges (the load's swing q6 past pi, measured 14.8 rad)."""
    q0 = np.random.default_rng(20250).uniform(-0.3, 0.3, (5, 7))[0]
    k = _run(tmp_path, q0, "saturation_aware", "saturation-aware", ", priority: timescale")
    assert k["stability"] == "diverged" and k["divergence"]["peak_rad"] > np.pi
