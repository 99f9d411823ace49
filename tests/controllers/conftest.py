"""Fixtures of the controller tests: the actuator FMU's allocation solver, built once."""

from __future__ import annotations

import pytest

from fmus.actuator import alloc_ctypes


@pytest.fixture(scope="session")
def alloc_lib(build_dir):
    """allocation.c (eq 10, exact) as a shared library, for motor forces in closed-loop runs."""
    return alloc_ctypes.build(build_dir / "alloc-controllers")
