"""Tests of cosim.observe.kpi: the envelope rate and its classes, the equilibrium, the generic statistics,
and the crane KPIs' stability checked against the closed-loop eigenvalues."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cosim.master import Result
from cosim.observe.kpi import (
    compute_kpis,
    envelope_rate,
    equilibrium,
    finite_rows,
    growth,
    response_time,
    signal_statistics,
    worst_class,
)
from cosim.run.runner import run_scenario

T50 = np.linspace(0.0, 20.0, 1001)  # 20 s at 50 Hz, as the studies log


def _swing(rate, t=T50, omega=2.7, c=0.0, a=0.1):
    return c + a * np.exp(rate * t) * np.cos(omega * t + 0.3)


@pytest.mark.parametrize("rate", [-0.5, -0.3367, -0.1, 0.05, 0.2])
@pytest.mark.parametrize("offset", [0.0, 0.19])
def test_rate_of_a_damped_or_growing_swing(rate, offset):
    f = envelope_rate(T50, _swing(rate, c=offset))
    assert f.klass == ("stable" if rate < 0 else "unstable")
    assert f.oscillating and f.n_points >= 6
    assert f.rate == pytest.approx(rate, rel=0.01)
    assert f.stderr < 0.01 * abs(rate)


def test_the_slowest_of_two_modes_is_measured():
    t = np.linspace(0.0, 20.0, 20001)
    x = _swing(-0.3, t) + 0.2 * np.exp(-2.0 * t) * np.sin(25.0 * t)
    assert envelope_rate(t, x).rate == pytest.approx(-0.3, rel=0.01)


def test_exponential_approach_without_oscillation():
    x = 0.19 + 0.1 * np.exp(-0.4 * T50)
    exact = envelope_rate(T50, x, eq=0.19)
    assert (exact.klass, exact.oscillating) == ("stable", False)
    assert exact.rate == pytest.approx(-0.4, rel=1e-9)
    own = envelope_rate(T50, x)  # about the final value: biased by what is left at the end
    assert own.klass == "stable" and own.rate == pytest.approx(-0.4, rel=0.05)


def test_undamped_swing_is_marginal():
    f = envelope_rate(T50, _swing(0.0))
    assert f.klass == "marginal" and abs(f.rate) < 1e-3 and not f.settled


def test_a_rate_the_run_cannot_resolve_is_marginal():
    f = envelope_rate(T50, _swing(-0.0008))  # 0.8 % over the 10 s window: under the 1 % resolution
    assert f.klass == "marginal"
    assert f.rate == pytest.approx(-0.0008, rel=0.05)  # measured, but not told apart from zero
    g = envelope_rate(T50, _swing(-0.0022))  # the 77 kg load's slowest (sampled) pole: 2.2 %
    assert g.klass == "stable" and g.rate == pytest.approx(-0.0022, rel=0.05)


def test_settled_to_a_noise_floor_is_stable():
    rng = np.random.default_rng(1)
    x = _swing(-0.8) + 1e-5 * rng.standard_normal(T50.size)
    f = envelope_rate(T50, x)
    assert f.klass == "stable" and f.settled


def test_a_noise_floor_above_the_settling_band_is_stable_once_the_error_shrank_tenfold():
    # as with the estimator in the loop: the swing decays into a floor of 2 % of its start
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 20.0, 1001)
    floor = 0.002 * np.sin(9.0 * t + rng.uniform(0, 2 * np.pi)) * rng.uniform(0.5, 1.5, t.size)
    f = envelope_rate(t, _swing(-0.6, t) + floor)
    assert not f.settled and f.klass == "stable"
    # the same floor on a record that never shrank tenfold is not called stable
    g = envelope_rate(t, 0.004 * np.cos(2.7 * t) + floor)
    assert g.klass == "marginal"


def test_a_slow_growth_after_a_large_transient_is_unstable():
    t = np.linspace(0.0, 20.0, 20001)
    x = _swing(-1.0, t) + 1e-4 * np.exp(0.3 * t) * np.sin(40.0 * t)
    f = envelope_rate(t, x)
    assert f.klass == "unstable" and f.rate == pytest.approx(0.3, rel=0.02)


def test_rest_nan_and_too_short_records():
    assert envelope_rate(T50, np.full(T50.size, 0.3)).klass == "stable"
    bad = _swing(-0.3)
    bad[500] = np.nan
    assert envelope_rate(T50, bad).klass == "undecided"
    t = np.linspace(0.0, 2.0, 101)
    assert envelope_rate(t, _swing(0.0, t)).klass == "undecided"  # under one period: no fit


def test_equilibrium_of_a_swing_and_of_an_approach():
    assert equilibrium(_swing(-0.3, c=0.19)) == pytest.approx(0.19, abs=2e-5)
    assert equilibrium(_swing(0.1, c=-0.2)) == pytest.approx(-0.2, abs=0.02 * 0.1 * math.exp(2.0))
    x = 0.19 + 0.1 * np.exp(-0.4 * T50)
    assert equilibrium(x) == x[-1]


def test_worst_class():
    assert worst_class(["stable", "marginal", "undecided"]) == "marginal"
    assert worst_class(["stable", "unstable", "marginal"]) == "unstable"
    assert worst_class(["unstable", "diverged", "stable"]) == "diverged"
    assert worst_class([]) == "stable"


def test_a_record_too_short_to_classify_says_why():
    """As the smoke sweep's old 2 s runs: a -0.34 1/s swing of 2.7 rad/s has no complete half-wave after 1 s."""
    t = np.linspace(0.0, 2.0, 2001)
    f = envelope_rate(t, _swing(-0.34, t, a=0.2))
    assert f.klass == "undecided" and f.basis == "no fit"
    assert f.reason.startswith("2 s is too short to classify: after 1 s the error shows 0 complete half-waves of the 4")
    # its half-period (pi / 2.7 = 1.16 s), measured about the short record's own (biased)
    # equilibrium: 1.7 s, so "about 17 s would do" (12 s do for the smoke sweep's default system)
    half = float(f.reason.split("half-period is about ")[1].split(" s")[0])
    assert 0.8 < half < 2.0 and "would do" in f.reason
    assert f.as_dict()["reason"] == f.reason
    assert "reason" not in envelope_rate(T50, _swing(-0.3)).as_dict()  # told: nothing to explain


def test_growth_measures_how_far_how_fast_and_when():
    t = np.linspace(0.0, 10.0, 10001)
    x = np.column_stack([0.05 * np.cos(3.0 * t), 0.2 * np.exp(0.8 * t) * np.abs(np.cos(t)) ** 0.0])
    g = growth(t, x, np.pi)
    assert g.passed and g.passed_column == 1 and g.column == 1
    assert g.start == 0.2 and g.peak == pytest.approx(0.2 * math.exp(8.0), rel=1e-12)
    assert g.t_passed == pytest.approx(math.log(np.pi / 0.2) / 0.8, abs=1e-3)  # 3.44 s, to the sample
    assert g.rate == pytest.approx(0.8, rel=1e-3)  # e-folding from the start level to the threshold
    assert g.factor == pytest.approx(math.exp(8.0), rel=1e-12)
    calm = growth(t, x[:, :1], np.pi)
    assert not calm.passed and calm.factor == 1.0 and math.isnan(calm.rate)


def test_finite_rows_is_what_was_simulated_before_a_nan():
    x = np.ones((5, 3))
    assert finite_rows(x) == 5
    x[3, 1] = np.nan
    assert finite_rows(x) == 3
    assert finite_rows(np.array([np.inf, 1.0])) == 0


def test_response_time_about_a_nonzero_equilibrium():
    x = _swing(-0.5, c=0.19)
    e = x - equilibrium(x)
    band = 0.01 * np.max(np.abs(e))
    rt = response_time(T50, e, band)
    # the envelope 0.1 exp(-0.5 t) enters the band at ln(0.1 / band) / 0.5 = 9.3 s; the swing's
    # last excursion out of it is within one half-period (pi / 2.7) before
    bound = math.log(0.1 / band) / 0.5
    assert rt is not None and bound - math.pi / 2.7 < rt <= bound + 0.02
    assert response_time(T50, x, 0.01 * np.max(np.abs(x))) is None  # about zero it never settles


def test_signal_statistics_and_generic_kpis():
    r = Result(
        ["b.y", "b.u"], np.array([0.0, 1.0, 2.0]), np.array([[1.0, 9.0], [-2.0, 9.0], [4.0, 9.0]]), outputs=["b.y"]
    )
    st = signal_statistics(r, r.outputs)
    assert st == {"b.y": {"min": -2.0, "max": 4.0, "mean": 1.0, "final": 4.0, "rms": math.sqrt(7.0)}}


# -- the crane KPIs on closed loops whose answer the eigenvalues give -------------------------

SCENARIO = """name: eig_{tag}
simulation: {{duration: {duration}, step: 0.001}}
parameters: {{plant.m_load: {m_load}}}
system: {{remove: [actuator, estimator]}}
initial_state: {{q: [0.0015, 0.002, 0.001, 0.0, 0.0, -0.001, -0.0015]}}
controller: {{name: composite, step: 0.001, gains: {{preset: sim-fl}}}}
logging: {{rate: {rate}}}
"""


def _sampled_slowest_rate(m_load: float) -> float:
    """ln|z| / dt of the slowest pole of the sampled closed loop at rest (CA-FL, 1 kHz)."""
    from controllers import build_controller
    from slungload.analysis.closed_loop import rest_loop

    return math.log(rest_loop({"m_load": m_load}, build_controller("sim-fl"), 1e-3).max_z) / 1e-3


@pytest.mark.parametrize(
    "m_load, duration, rate, klass",
    [
        pytest.param(1.4, 20.0, 50, "stable", id="1.4kg-stable"),
        pytest.param(100.0, 10.0, 500, "unstable", id="100kg-unstable", marks=pytest.mark.slow),
        # just past the Fig 15 boundary (77.45 kg continuous, a little lower at 1 kHz): +0.0056 1/s
        pytest.param(78.0, 20.0, 500, "unstable", id="78kg-unstable", marks=pytest.mark.slow),
    ],
)
def test_stability_agrees_with_the_closed_loop_eigenvalues(m_load, duration, rate, klass, tmp_path, plant_fmu):
    expected = _sampled_slowest_rate(m_load)
    assert (expected < 0) == (klass == "stable")  # -0.3367 1/s at 1.4 kg, +0.1776 1/s at 100 kg
    sc = tmp_path / "s.yaml"
    sc.write_text(SCENARIO.format(tag=int(m_load), duration=duration, m_load=m_load, rate=rate))
    k = run_scenario(sc, tmp_path / "out").kpis
    assert k["stability"] == klass and k["stable"] is (klass == "stable")
    fit = k["stability_fit"]
    assert fit["rate_1_s"] == pytest.approx(expected, rel=0.01)
    assert fit["stderr_1_s"] < 0.01 * abs(expected)
    assert json.loads((tmp_path / "out" / "kpis.json").read_text())["stability"] == klass


@pytest.mark.slow
@pytest.mark.parametrize("m_load", [75.0, 77.0, 77.5, 78.0, 80.0])
def test_the_load_boundary_rate_is_the_sampled_loops_slowest_pole(m_load, tmp_path, plant_fmu):
    """The Fig 15 boundary runs (CA-FL, no actuator limits, 1 % of scenario 2, 20 s at 1 kHz): the
    run-level rate against ``ln|z| / dt`` of the sampled loop's slowest pole (-0.01784, -0.002202,
    +0.001708, +0.005618, +0.02126 1/s). Measured: within 0.03, 0.19, 2.0, 0.05 and 0.04 %; 77.5 kg
    grows by 1.7 % over the fitted 10 s, so it is the least precise. The class follows the pole."""
    expected = _sampled_slowest_rate(m_load)
    sc = tmp_path / "s.yaml"
    sc.write_text(SCENARIO.format(tag=int(m_load), duration=20.0, m_load=m_load, rate=50))
    k = run_scenario(sc, tmp_path / "out").kpis
    assert k["stability"] == ("stable" if expected < 0 else "unstable")
    assert k["stability_fit"]["joint"] in ("q4", "q5")  # the platform swing: its pole, not a harmonic
    assert k["stability_fit"]["rate_1_s"] == pytest.approx(expected, rel=0.03)


def test_a_system_without_our_plant_gets_generic_statistics(tmp_path, tiny_fmu):
    sc = tmp_path / "g.yaml"
    sc.write_text(
        "name: generic\nsimulation: {duration: 0.1, step: 0.01}\n"
        "system:\n  remove: [plant, actuator, estimator]\n"
        f"  blocks:\n    tiny: {{fmu: {tiny_fmu}, step: 0.01, parameters: {{k: 2.0}}}}\n"
        "events:\n  - {at: 0.0, set: {'tiny.u[1]': 1.0}}\n"
    )
    out = run_scenario(sc, tmp_path / "out")
    k = json.loads((tmp_path / "out" / "kpis.json").read_text())
    assert k["status"] == "ok" and "stable" not in k and "stability" not in k
    assert sorted(k["signals"]) == ["tiny.x[1]", "tiny.x[2]", "tiny.y"]  # outputs, not inputs
    x1 = out.result["tiny.x[1]"]
    assert k["signals"]["tiny.x[1]"] == {
        "min": float(x1.min()),
        "max": float(x1.max()),
        "mean": float(x1.mean()),
        "final": float(x1[-1]),
        "rms": float(np.sqrt(np.mean(x1**2))),
    }
    assert k["signals"]["tiny.x[1]"]["final"] == pytest.approx(0.2, rel=1e-12)  # x' = k u = 2 for 0.1 s


def test_crane_kpis_apply_with_our_plant():
    r = Result(
        [f"plant.q[{i}]" for i in range(1, 8)],
        T50,
        np.column_stack([_swing(-0.3)] * 7),
        outputs=[f"plant.q[{i}]" for i in range(1, 8)],
    )
    k = compute_kpis(r)
    assert "signals" not in k and k["stability"] == "stable"
    assert k["stability_fit"]["rate_1_s"] == pytest.approx(-0.3, rel=0.01)
