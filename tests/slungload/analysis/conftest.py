"""Fixtures of the analysis tests: the twin and the operating points studied."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.plant.twin import PlantTwin
from slungload.analysis import OperatingPoint, find_equilibrium, holding_inputs

#: Section V.C of the paper: "can be considered as an equilibrium point".
Q_VC = (0.0, 0.19, 0.0, 0.0, 0.01, 0.0, -0.20)


@pytest.fixture(scope="session")
def twin():
    return PlantTwin()


@pytest.fixture(scope="session")
def points(twin):
    """name -> OperatingPoint: rest, a constant wind on the platform (Fig 9, 3.8 N on x and y),
    and the exact equilibrium nearest the V.C configuration under the wrench that best holds it."""
    wind = find_equilibrium(twin, F_wind_platform=[3.8, 3.8, 0.0])
    held, _ = holding_inputs(twin, Q_VC)
    vc = find_equilibrium(twin, u=held.u, q_guess=Q_VC)
    return {"rest": OperatingPoint.rest(), "wind": wind, "vc": vc}


def rel_diff(X, Y) -> float:
    """max |X - Y| / max |Y|: the relative difference the acceptance asks for."""
    return float(np.max(np.abs(np.asarray(X) - np.asarray(Y))) / np.max(np.abs(np.asarray(Y))))
