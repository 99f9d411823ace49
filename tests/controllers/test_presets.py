"""Gain presets: every one builds; names, laws and overrides are checked."""

from __future__ import annotations

import pytest

from controllers import (
    CompositeController,
    GainError,
    OperationalSpaceController,
    SuperpositionController,
    build_controller,
    make_law,
    preset_gains,
)
from controllers.presets import PRESETS


@pytest.mark.parametrize("name,law", [(n, law) for n, p in PRESETS.items() for law in (p.law, *p.laws)])
def test_every_preset_builds_with_each_of_its_laws(name, law):
    ctrl = build_controller(name, law=law)
    assert ctrl(0.0, [0.0] * 7, [0.0] * 7).tolist() == [0.0, 0.0, 0.0]


def test_gains_as_printed_and_copied():
    g = preset_gains("sim-pd")
    assert g["K_ps"] == [3500, 3500, 50] and g["K_df"] == [100, 100]
    g["K_ps"][0] = 0
    assert preset_gains("sim-pd")["K_ps"][0] == 3500
    assert preset_gains("tuned-50kg")["K_ds"] == [9744, 9744, 651]
    assert preset_gains("indoor")["K_dm"] == [0.0045, 0.0045]
    assert preset_gains("crane-osc")["K_po"] == [40, 40, 0.27]


def test_law_and_options_follow_the_preset():
    assert isinstance(build_controller("sim-fl"), CompositeController)
    sa = build_controller("sim-pd", law="superposition")
    assert isinstance(sa, SuperpositionController) and sa.slow == "pd"
    assert build_controller("sim-pd", slow="fl").slow == "fl"
    osc = build_controller("crane-osc")
    assert isinstance(osc, OperationalSpaceController) and osc.params.L1 == 3.7
    assert build_controller("tuned-50kg").params.m_load == 1.4  # nominal keeps 1.4 kg


def test_overrides_and_refusals():
    ctrl = build_controller("sim-fl", gains={"K_is": [1, 1, 1]})
    assert ctrl.stateful
    with pytest.raises(KeyError, match="unknown gain preset 'nope'"):
        build_controller("nope")
    with pytest.raises(GainError, match="is for osc, not 'composite'"):
        build_controller("crane-osc", law="composite")
    with pytest.raises(GainError, match="unknown control law"):
        make_law("pid")
