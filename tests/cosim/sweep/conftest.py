"""Fixtures of the sweep tests: a short base scenario and sweep files written next to it."""

from __future__ import annotations

from pathlib import Path

import pytest

BASE = """\
name: short
simulation: {duration: 0.5, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
logging: {rate: 50}
"""


@pytest.fixture
def write_sweep(tmp_path: Path):
    """``write_sweep(text, base=BASE) -> path`` of a sweep file whose ``base: short.yaml`` is written too."""

    def write(text: str, base: str = BASE, name: str = "sweep.yaml") -> Path:
        (tmp_path / "short.yaml").write_text(base)
        p = tmp_path / name
        p.write_text(text)
        return p

    return write
