"""Linear analysis of the slung-load system: equilibria, linearization, modes, margins, sweeps."""

from .closed_loop import RestLoop, close_loop, dominant, linearize_controller, loop_transfer, rest_loop
from .controllability import pbh
from .equilibrium import (
    OperatingPoint,
    closed_loop_equilibrium,
    find_equilibrium,
    holding_inputs,
    static_residual,
)
from .exact import exact_linearization, exact_matrices
from .fmu_linear import FmuStateWarning, fmu_linearization
from .margins import loop_margins, mimo_margins, siso_margins
from .modes import TimeScaleWarning, modes, separation
from .names import ALL_INPUTS, STATE_NAMES, WRENCH, named_ss
from .prediction import predict_and_measure
from .report import analyze, write_analysis
from .sweeps import closed_loop_sweep, open_loop_sweep, wind_sweep

__all__ = [
    "OperatingPoint",
    "find_equilibrium",
    "closed_loop_equilibrium",
    "holding_inputs",
    "static_residual",
    "exact_linearization",
    "exact_matrices",
    "fmu_linearization",
    "FmuStateWarning",
    "modes",
    "separation",
    "TimeScaleWarning",
    "pbh",
    "linearize_controller",
    "close_loop",
    "loop_transfer",
    "dominant",
    "rest_loop",
    "RestLoop",
    "siso_margins",
    "mimo_margins",
    "loop_margins",
    "open_loop_sweep",
    "closed_loop_sweep",
    "wind_sweep",
    "predict_and_measure",
    "analyze",
    "write_analysis",
    "ALL_INPUTS",
    "STATE_NAMES",
    "WRENCH",
    "named_ss",
]
