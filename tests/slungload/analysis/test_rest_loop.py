"""The rest-loop analysis (integral action included), and the findings of the heavy-load studies it explains."""

import numpy as np
import pytest

from controllers import build_controller
from fmus.plant.twin import PlantTwin
from slungload.analysis import exact_linearization
from slungload.analysis.closed_loop import close_loop, closed_loop_eigenvalues, linearize_controller, rest_loop

I_ZZ = 0.0682  # platform yaw inertia of the default plant (Section V)


def test_tuned_set_yaw_pole_breaks_the_1khz_loop():
    # the printed yaw D gain 651 gives a pole at -651 / I_zz: stable continuous, not at 1 kHz
    loop = rest_loop({"m_load": 50.0}, build_controller("tuned-50kg", {"m_load": 1.4}), 1e-3)
    assert loop.max_real < 0
    assert loop.fastest == pytest.approx(651 / I_ZZ, rel=1e-3)
    assert loop.max_z > 2.0
    fine = rest_loop({"m_load": 50.0}, build_controller("tuned-50kg", {"m_load": 1.4}), 1e-4)
    assert fine.max_z < 1.0


@pytest.mark.parametrize("m_load", [50.0, 100.0])
def test_tuned_set_with_yaw_d_65_is_stable_at_1khz(m_load):
    ctrl = build_controller("tuned-50kg", {"m_load": 1.4}, gains={"K_ds": [9744, 9744, 65.1]})
    assert rest_loop({"m_load": m_load}, ctrl, 1e-3).max_z < 1.0


def test_50kg_loop_is_only_conditionally_stable():
    loop = rest_loop({"m_load": 50.0}, build_controller("sim-fl", {"m_load": 1.4}), 1e-3)
    assert loop.max_real < 0 and loop.min_stable_gain == 1.0  # half the wrench: unstable
    nominal = rest_loop({}, build_controller("sim-fl"), 1e-3)
    assert nominal.min_stable_gain <= 0.2


def test_100kg_loop_is_linearly_unstable():
    loop = rest_loop({"m_load": 100.0}, build_controller("sim-fl", {"m_load": 1.4}), 1e-3)
    assert loop.max_real > 0 and 100 < loop.frequency < 115 and loop.max_z > 1.0


def test_crane_stiff_load_gains_stabilize_what_the_paper_set_does_not():
    crane = {"L1": 3.7, "L2": 0.45, "L3": 1.0, "m_hook": 15.0, "m_load": 22.0}
    paper = rest_loop(crane, build_controller("crane-osc", crane), 2e-3)
    ours = rest_loop(crane, build_controller("crane-osc", crane, gains={"K_pl": [200, 200], "K_dl": [20, 20]}), 2e-3)
    assert paper.max_real > 0.5 and paper.min_stable_gain is None
    assert ours.max_real < 0 and ours.max_z < 1.0
    assert np.isfinite(ours.eig).all()


def test_a_law_with_integral_action_is_analysed_with_its_integrators():
    """Fig 11b's law (eq 36): its three integrators are states of the loop; without them the
    loop's slowest pole would read -0.381 1/s (the proportional part alone), with them -0.264."""

    def law():
        return build_controller("sim-pd-integral")

    loop = rest_loop({"m_load": 5.0}, law(), 1e-3)
    assert loop.eig.size == 17 and loop.eig_sampled.size == 17
    ref = closed_loop_eigenvalues(
        close_loop(exact_linearization(PlantTwin({"m_load": 5.0})), linearize_controller(law()))
    )
    assert np.sort_complex(loop.eig) == pytest.approx(np.sort_complex(ref), abs=1e-9)
    assert loop.max_real == pytest.approx(-0.2643, abs=5e-5)
    # the sampled loop's slowest |z| is exp(Re dt) of the continuous one to the ZOH's O(dt) error
    fine = rest_loop({"m_load": 5.0}, law(), 1e-5)
    assert np.log(fine.max_z) / 1e-5 == pytest.approx(fine.max_real, rel=1e-3)
