"""Shared fixtures: build allocation.c into a shared library once per session."""

from __future__ import annotations

import pytest

from fmus.actuator import alloc_ctypes

# per-session statistics printed in the terminal summary (objective gaps etc.)
ALLOC_STATS: dict[str, dict] = {}


@pytest.fixture(scope="session")
def alloc_lib(tmp_path_factory) -> alloc_ctypes.AllocLib:
    """allocation.c compiled with the strict project flags (-Werror ...)."""
    return alloc_ctypes.build(tmp_path_factory.mktemp("alloc"))


@pytest.fixture(scope="session")
def alloc_stats() -> dict:
    return ALLOC_STATS


def pytest_terminal_summary(terminalreporter):
    if not ALLOC_STATS:
        return
    terminalreporter.section("allocation verification statistics")
    for key in sorted(ALLOC_STATS):
        items = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in ALLOC_STATS[key].items())
        terminalreporter.write_line(f"{key}: {items}")
