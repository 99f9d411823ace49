"""Named gain sets of the paper (and of the LQR), and building a controller by law or preset name.

Each :class:`Preset` records the law it was published with, its gains as printed, the
controller's nominal model parameters (where they differ from the paper's defaults), the plant
the paper applied it to, and where it comes from.  ``build_controller("sim-fl")`` gives the
composite controller with the V.B gains; ``build_controller("sim-fl", law="superposition")``
the superposition one (the paper uses the same gains for both).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field

from .base import Controller, GainError
from .lqr import LqrController
from .osc import OperationalSpaceController
from .saturation import SaturationAwareController
from .timescale import CompositeController, SuperpositionController

__all__ = ["Preset", "PRESETS", "LAWS", "TABLE_I", "preset_gains", "build_controller", "make_law"]

#: Table I of the paper: the initial joint angles (rad) of scenarios 1 and 2.
TABLE_I = {
    "scenario-1": (0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.15),
    "scenario-2": (0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15),
}

#: Law names -> controller classes.
LAWS = {
    "composite": CompositeController,
    "superposition": SuperpositionController,
    "osc": OperationalSpaceController,
    "lqr": LqrController,
    "saturation_aware": SaturationAwareController,
}


@dataclass(frozen=True)
class Preset:
    """A named gain set: the law, its options, the gains, the nominal model and the plant used."""

    law: str
    gains: Mapping
    source: str
    options: Mapping = field(default_factory=dict)  # e.g. {"slow": "pd"}
    nominal: Mapping = field(default_factory=dict)  # controller's model parameters (FMU names)
    plant: Mapping = field(default_factory=dict)  # the plant the paper used them on
    laws: tuple = ()  # other laws the paper uses them with
    note: str = ""


PRESETS: dict[str, Preset] = {
    "sim-fl": Preset(
        "composite",
        options={"slow": "fl"},
        laws=("superposition",),
        gains={
            "K_ps": [300, 300, 50],
            "K_ds": [250, 250, 20],
            "K_pm": [3500, 3500],
            "K_dm": [500, 500],
            "K_pf": [1000, 1000],
            "K_df": [100, 100],
        },
        source="Section V.B (Table II rows S1/S2 CA and SA)",
    ),
    "sim-pd": Preset(
        "composite",
        options={"slow": "pd"},
        laws=("superposition",),
        gains={
            "K_ps": [3500, 3500, 50],
            "K_ds": [3000, 3000, 20],
            "K_pm": [3000, 3000],
            "K_dm": [100, 100],
            "K_pf": [1000, 1000],
            "K_df": [100, 100],
        },
        source="Section V.B, PD slow dynamics (Table II rows S2 CA/SA PD); fast gains kept",
    ),
    "sim-pd-integral": Preset(
        "composite",
        options={"slow": "pd"},
        laws=("superposition",),
        gains={
            "K_ps": [3500, 3500, 50],
            "K_ds": [3000, 3000, 20],
            "K_pm": [3000, 3000],
            "K_dm": [100, 100],
            "K_pf": [1000, 1000],
            "K_df": [100, 100],
            "K_is": [3000, 3000, 30],
        },
        source="sim-pd with integral action on the slow loop (eq 36, Fig 11)",
        note="the paper gives no K_is; ours: slowest closed-loop pole of the 17-state linearization at -0.26 1/s",
    ),
    "tuned-50kg": Preset(
        "superposition",
        options={"slow": "pd"},
        laws=("composite",),
        plant={"m_load": 50.0},
        gains={
            "K_ps": [12162, 12162, 174],
            "K_ds": [9744, 9744, 651],
            "K_pm": [10424, 10424],
            "K_dm": [324, 324],
            "K_pf": [3474, 3474],
            "K_df": [324, 324],
        },
        source="Section V.G (Fig 18), superposition approach",
        note="the nominal model keeps the 1.4 kg load (with a 50 kg nominal model the loop is "
        "unstable at rest: max Re +0.17 CA, +0.52 SA, at 78 rad/s); the sim-pd gains times "
        "about 3.47 (P) and 3.25 (D), except the yaw D gain 651 = 32.6 x 20 (65.1 would "
        "fit the pattern); kept as printed",
    ),
    "indoor": Preset(
        "composite",
        options={"slow": "pd"},
        laws=("superposition",),
        gains={
            "K_ps": [17.31, 17.31, 0.4],
            "K_ds": [12.65, 12.65, 0.2],
            "K_pm": [5, 5],
            "K_dm": [0.0045, 0.0045],
            "K_pf": [0.1, 0.1],
            "K_df": [0.12, 0.12],
        },
        source="Section VI.A (indoor experiment, Fig 20); motors limited to 9 N there",
        note="does not stabilize our model at rest (max Re +5.27 CA, +9.16 SA)",
    ),
    "crane-osc": Preset(
        "osc",
        nominal={"L1": 3.7, "L2": 0.45, "m_load": 22.0},
        plant={"L1": 3.7, "L2": 0.45, "m_load": 22.0},
        gains={"K_po": [40, 40, 0.27], "K_do": [18, 18, 0.1], "K_pl": [2, 2], "K_dl": [0.002, 0.002]},
        source="Section VI.B (overhead crane, Figs 21-23); 75 % thrust limit there",
        note="the paper gives neither L3 nor the hook mass of the crane setup",
    ),
    "lqr": Preset(
        "lqr",
        options={"envelope": tuple(TABLE_I.values())},
        gains={"alpha": 0.8, "rho": 1e4, "margin": 0.9},
        source="beyond the paper: LQR with prescribed degree of stability 0.8/s, near-least-"
        "effort input weight; from Table I's initial states the wrench stays within 90 % "
        "of what the 20 N motors realize",
    ),
    "saturation-aware": Preset(
        "saturation_aware",
        options={"envelope": tuple(TABLE_I.values())},
        gains={"alpha": 0.8, "rho": 1e4, "margin": 0.9, "wrench_margin": 0.98},
        source="beyond the paper: the lqr preset's gain, its fast, medium-fast and slow terms admitted "
        "in that order into 98 % of the wrenches the motors realize (controllers/saturation.py)",
    ),
}

# Options of each law a preset may carry over (the rest apply to its main law only).
_OPTIONS = {
    "composite": {"slow", "reference", "anti_windup", "tracking_time"},
    "superposition": {"slow", "reference", "anti_windup", "tracking_time"},
    "osc": {"reference"},
    "lqr": {"envelope", "allocation", "f_max", "reference"},
    "saturation_aware": {"envelope", "allocation", "f_max", "reference", "priority"},
}


def preset_gains(name: str) -> dict:
    """A fresh copy of the gains of preset ``name``.

    Examples
    --------
    >>> preset_gains("sim-fl")["K_ps"]
    [300, 300, 50]
    """
    if name not in PRESETS:
        raise KeyError(f"unknown gain preset {name!r} (known: {', '.join(PRESETS)})")
    return copy.deepcopy(dict(PRESETS[name].gains))


def make_law(law: str, params=None, gains: Mapping | None = None, **options) -> Controller:
    """The controller of law ``law`` (a key of :data:`LAWS`) from (params, gains, options).

    Examples
    --------
    >>> make_law("superposition", gains=preset_gains("sim-fl")).approach
    'superposition'
    """
    if law not in LAWS:
        raise GainError([f"unknown control law {law!r} (known: {', '.join(LAWS)})"])
    return LAWS[law](params, gains, **options)


def build_controller(
    name: str, params=None, *, law: str | None = None, gains: Mapping | None = None, **options
) -> Controller:
    """The controller of preset ``name``, optionally with another law, gain overrides, options.

    ``params`` defaults to the preset's nominal model (the paper's defaults updated with
    :attr:`Preset.nominal`); ``gains`` entries replace the preset's.

    Examples
    --------
    >>> ctrl = build_controller("sim-pd", law="superposition")
    >>> type(ctrl).__name__, ctrl.slow
    ('SuperpositionController', 'pd')
    """
    if name not in PRESETS:
        raise KeyError(f"unknown gain preset {name!r} (known: {', '.join(PRESETS)})")
    pre = PRESETS[name]
    law = law or pre.law
    if law != pre.law and law not in pre.laws:
        known = ", ".join((pre.law, *pre.laws))
        raise GainError([f"preset {name!r} is for {known}, not {law!r}"])
    g = preset_gains(name)
    g.update(gains or {})
    if params is None and pre.nominal:
        params = dict(pre.nominal)
    opts = {k: v for k, v in pre.options.items() if k in _OPTIONS[law]}
    opts.update(options)
    return make_law(law, params, g, **opts)
