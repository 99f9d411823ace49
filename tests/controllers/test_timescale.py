"""Composite and superposition laws: equations, eigenvalues, stabilization, integral action.

Measured figures are asserted with tolerances so that they are documented here (and a change in
them is noticed): closed-loop eigenvalues at the origin, response times (1 % of peak |q|),
the wrench commanded at t = 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import CompositeController, GainError, SuperpositionController, preset_gains
from controllers.presets import TABLE_I, build_controller
from fmus.plant.twin import PlantTwin
from slungload.analysis.prediction import simulate_zoh

from .loop import WrenchBox, loop_eigenvalues, settling_time
from .reference import python_twin, timescale_law

SEED = 20261216
LAWS = {"composite": CompositeController, "superposition": SuperpositionController}
CASES = [
    ("composite", "fl", "sim-fl"),
    ("superposition", "fl", "sim-fl"),
    ("composite", "pd", "sim-pd"),
    ("superposition", "pd", "sim-pd"),
]
IDS = [f"{a[:2].upper()}-{s}" for a, s, _ in CASES]


@pytest.fixture(scope="module")
def plant():
    return PlantTwin(backend="c")


def _states(n=6):
    rng = np.random.default_rng(SEED)
    return [(rng.uniform(-0.5, 0.5, 7), rng.uniform(-1.5, 1.5, 7)) for _ in range(n)]


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("state", _states(), ids=lambda s: f"q1={s[0][0]:+.3f}")
def test_law_equals_numpy_transcription(case, state):
    approach, slow, preset = case
    q, qd = state
    gains = preset_gains(preset)
    ctrl = LAWS[approach](gains=gains, slow=slow)
    ref = timescale_law(python_twin(), q, qd, gains, approach, slow)
    np.testing.assert_allclose(ctrl(0.0, q, qd), ref, rtol=1e-9, atol=1e-9)
    terms = ctrl.terms(0.0, q, qd)
    total = terms["u_s"] + np.r_[terms["u_m"], 0.0] + np.r_[terms["u_f"], 0.0]
    np.testing.assert_allclose(total, ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_law_with_integral_equals_eq36(case):
    approach, slow, preset = case
    q, qd = _states(1)[0]
    gains = {**preset_gains(preset), "K_is": [1000.0, 800.0, 20.0]}
    ctrl = LAWS[approach](gains=gains, slow=slow)
    ctrl.step(0.0, q, qd, 0.01)  # integrator: 0.01 * (0 - q_s)
    z = ctrl.integral
    np.testing.assert_allclose(z, -0.01 * q[:3], rtol=1e-15)
    ref = timescale_law(python_twin(), q, qd, gains, approach, slow, z=z)
    np.testing.assert_allclose(ctrl(0.0, q, qd), ref, rtol=1e-9, atol=1e-9)
    ctrl.reset()
    assert not ctrl.integral.any()


# -- closed-loop eigenvalues at the origin ---------------------------------------------------
# (approach, preset, plant parameters, measured max Re): all in the left half plane.  The
# controllers keep their preset's nominal model (1.4 kg load) whatever the plant's load (V.E).
STABLE = [
    ("composite", "sim-fl", {}, -0.3367),
    ("superposition", "sim-fl", {}, -0.3323),
    ("composite", "sim-pd", {}, -0.3819),
    ("superposition", "sim-pd", {}, -0.3828),
    ("composite", "sim-fl", {"m_load": 0.14}, -0.3616),  # Fig 14/15
    ("composite", "sim-fl", {"m_load": 14.0}, -0.3391),
    ("composite", "sim-fl", {"m_load": 50.0}, -0.2129),
    ("superposition", "tuned-50kg", {"m_load": 50.0}, -0.2673),  # Fig 18 (the yaw pole)
    ("composite", "tuned-50kg", {"m_load": 50.0}, -0.2673),
]


@pytest.mark.parametrize(
    "approach,preset,plant_params,max_re",
    STABLE,
    ids=[f"{a[:2].upper()}-{p}-{pp.get('m_load', 1.4)}kg" for a, p, pp, _ in STABLE],
)
def test_preset_closed_loop_is_stable(approach, preset, plant_params, max_re):
    ctrl = build_controller(preset, law=approach)
    tw = PlantTwin(plant_params, backend="c")
    eig = loop_eigenvalues(tw, ctrl)
    assert eig.real.max() == pytest.approx(max_re, abs=2e-3), sorted(eig, key=lambda e: -e.real)[:4]


@pytest.mark.parametrize("approach", ["composite", "superposition"])
@pytest.mark.xfail(
    strict=True,
    reason="with a 50 kg *nominal* model the tuned gains of V.G do not "
    "stabilize the 50 kg plant at rest (max Re +0.17 CA, +0.52 SA at 78 rad/s)",
)
def test_tuned_gains_with_a_50kg_nominal_model(approach):
    ctrl = build_controller("tuned-50kg", law=approach, params={"m_load": 50.0})
    tw = PlantTwin({"m_load": 50.0}, backend="c")
    assert loop_eigenvalues(tw, ctrl).real.max() < 0


@pytest.mark.parametrize("approach", ["composite", "superposition"])
@pytest.mark.xfail(
    strict=True,
    reason="the indoor-experiment gains of VI.A do not stabilize our "
    "model at rest (max Re +5.27 CA, +9.16 SA): with K_pm = 5, K_pf = 0.1 the FL "
    "terms cancel the swing's gravity stiffness and put back almost none",
)
def test_indoor_gains_closed_loop_is_stable(plant, approach):
    ctrl = build_controller("indoor", law=approach)
    assert loop_eigenvalues(plant, ctrl).real.max() < 0


def test_slow_pd_needs_the_inverse_transpose(plant):
    """Eq 14/19 with J_s^-1 instead of J_s^-T destabilizes the loop (J_s is skew at rest)."""
    tw = python_twin()
    gains = preset_gains("sim-pd")

    class Wrong:
        def __call__(self, t, q, qd):
            return timescale_law(tw, q, qd, gains, "superposition", "pd", transpose=False)

    assert loop_eigenvalues(plant, Wrong()).real.max() > 1.0


# -- stabilization of Table I's scenarios ----------------------------------------------------
# (approach, slow, preset, scenario, response time q6, q7 [s], |u(0)| [N]), ideal actuators.
RUNS = [
    ("composite", "fl", "sim-fl", "scenario-1", 11.54, 11.55, 1150),
    ("superposition", "fl", "sim-fl", "scenario-1", 11.57, 11.57, 1147),
    ("composite", "fl", "sim-fl", "scenario-2", 13.14, 13.07, 2177),
    ("superposition", "fl", "sim-fl", "scenario-2", 14.07, 13.10, 2185),
    ("composite", "pd", "sim-pd", "scenario-2", 11.51, 11.40, 1589),
    ("superposition", "pd", "sim-pd", "scenario-2", 11.51, 11.39, 1589),
]


@pytest.mark.parametrize(
    "approach,slow,preset,scenario,rt6,rt7,u0", RUNS, ids=[f"{a[:2].upper()}-{s}-{sc[-1]}" for a, s, _, sc, *_ in RUNS]
)
def test_table_i_scenarios_are_stabilized(plant, approach, slow, preset, scenario, rt6, rt7, u0):
    ctrl = LAWS[approach](gains=preset_gains(preset), slow=slow)
    q0 = np.array(TABLE_I[scenario])
    # the known fact: the paper's gains command about a kilonewton at t = 0
    assert np.linalg.norm(ctrl(0.0, q0, np.zeros(7))) == pytest.approx(u0, rel=2e-3)
    run = simulate_zoh(plant, ctrl, q0, T=20.0)
    t6, t7 = settling_time(run, 5), settling_time(run, 6)
    assert t6 == pytest.approx(rt6, abs=0.05) and t7 == pytest.approx(rt7, abs=0.05)
    assert np.abs(run.X[-1, :7]).max() < 5e-4


# -- integral action and anti-windup ---------------------------------------------------------
def test_integral_action_removes_the_wind_offset(plant):
    """3.8 N of wind on the platform (5 m/s, V.E): PD leaves an offset, eq 36 removes it."""
    wind = (3.8, 3.8, 0.0)
    plain = simulate_zoh(plant, build_controller("sim-pd"), np.zeros(7), T=40.0, wind_platform=wind)
    integ = simulate_zoh(plant, build_controller("sim-pd-integral"), np.zeros(7), T=40.0, wind_platform=wind)
    offset = np.abs(plain.X[-1, :2]).min()
    assert offset > 4e-4
    assert np.abs(integ.X[-1, :2]).max() < 0.02 * offset
    np.testing.assert_allclose(integ.u[-1, :2], [-3.8, -3.8], atol=1e-3)  # wind compensated


@pytest.mark.parametrize("mode", ["none", "conditional", "back-calculation"])
def test_anti_windup_with_a_fully_saturated_actuator(mode):
    """Nothing realized, constant error: 'none' winds up, the others stay bounded."""
    ctrl = build_controller("sim-pd-integral", anti_windup=mode)
    q = np.array([0.05, -0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    for k in range(5000):
        ctrl.step(k * 1e-3, q, np.zeros(7), 1e-3)
        ctrl.applied(np.zeros(3))
    z = np.abs(ctrl.integral[:2])
    if mode == "none":
        np.testing.assert_allclose(z, 5.0 * 0.05, rtol=1e-9)
    elif mode == "conditional":
        assert z.max() == 0.0
    else:
        assert z.max() < 0.05 * 5.0 * 0.05


@pytest.mark.parametrize("mode", ["conditional", "back-calculation"])
def test_the_actuators_saturation_flag_decides(mode):
    """A wrench that differs from the command (a motor lag) but is flagged attainable does not
    stop the integration; the same difference flagged saturated does."""
    ctrl = build_controller("sim-pd-integral", anti_windup=mode)
    q = np.array([0.05, -0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    ctrl.step(0.0, q, np.zeros(7), 1e-3)
    ctrl.applied(np.zeros(3), saturated=False)
    np.testing.assert_allclose(ctrl.integral[:2], [-5e-5, 5e-5], rtol=1e-12)
    ctrl.step(1e-3, q, np.zeros(7), 1e-3)
    ctrl.applied(np.zeros(3), saturated=True)
    assert np.all(np.abs(ctrl.integral[:2]) < 1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["none", "conditional", "back-calculation"])
def test_anti_windup_in_the_loop(plant, mode):
    """7.9 N of wind for 10 s against a 5 N actuator: without anti-windup the integrator
    winds up and the platform overshoots when the wind stops; with it, no overshoot."""
    ctrl = build_controller("sim-pd-integral", anti_windup=mode)
    run = simulate_zoh(
        plant,
        ctrl,
        np.zeros(7),
        T=25.0,
        actuator=WrenchBox([5.0, 5.0, 5.0]),
        wind_platform=(7.9, 7.9, 0.0),
        wind_until=10.0,
    )
    at_release = np.abs(run.X[10000, :2])
    after = np.abs(run.X[10000:, :2]).max(axis=0)
    if mode == "none":
        assert np.all(after > 2.0 * at_release)
    else:
        assert np.all(after <= 1.01 * at_release)
        assert np.abs(run.X[-1, :7]).max() < 2e-3


def test_options_are_checked_all_at_once():
    with pytest.raises(GainError) as info:
        CompositeController(
            gains={"K_ps": [1, 2]}, slow="lqr", anti_windup="maybe", tracking_time=0.0, reference=[0.0] * 6
        )
    text = str(info.value)
    for part in (
        "slow must be",
        "anti_windup must be",
        "tracking_time",
        "reference",
        "missing gain 'K_pm'",
        "K_ps: expected 3",
    ):
        assert part in text
