"""Linear analysis of the slung-load system: equilibria, linearization, modes, margins, sweeps."""

from .equilibrium import OperatingPoint, find_equilibrium, holding_inputs, static_residual
from .exact import exact_linearization, exact_matrices
from .names import ALL_INPUTS, STATE_NAMES, WRENCH, named_ss

__all__ = [
    "OperatingPoint",
    "find_equilibrium",
    "holding_inputs",
    "static_residual",
    "exact_linearization",
    "exact_matrices",
    "ALL_INPUTS",
    "STATE_NAMES",
    "WRENCH",
    "named_ss",
]
