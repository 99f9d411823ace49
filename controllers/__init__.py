"""Control laws for the suspended platform: composite, superposition, OSC, LQR, saturation-aware (no FMUs here)."""

from .base import Controller, GainError
from .lqr import LqrController, design_lqr
from .model import NominalModel
from .osc import OperationalSpaceController
from .presets import LAWS, PRESETS, TABLE_I, build_controller, make_law, preset_gains
from .saturation import SaturationAwareController
from .timescale import CompositeController, SuperpositionController

__all__ = [
    "Controller",
    "GainError",
    "NominalModel",
    "CompositeController",
    "SuperpositionController",
    "OperationalSpaceController",
    "LqrController",
    "design_lqr",
    "SaturationAwareController",
    "LAWS",
    "PRESETS",
    "TABLE_I",
    "build_controller",
    "make_law",
    "preset_gains",
]
