"""Sweeps and Monte Carlo campaigns over scenario keys: ``run_sweep`` and what it is made of."""

from __future__ import annotations

from .campaign import check_systems, run_sweep, validate_sweep
from .spec import Case, Sweep, is_sweep_file, key_path, load_sweep, parse_sweep

__all__ = [
    "Case",
    "Sweep",
    "check_systems",
    "is_sweep_file",
    "key_path",
    "load_sweep",
    "parse_sweep",
    "run_sweep",
    "validate_sweep",
]
