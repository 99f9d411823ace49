"""Linearizing the plant FMU by finite differences agrees with the exact linearization."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import errors
from slungload.analysis import exact_matrices
from slungload.analysis.fmu_linear import FmuStateWarning, fmu_linearization, start_name

from .conftest import rel_diff

FD = {"logm": {"n_substeps": 10}, "richardson": {"n_substeps": 1}}


@pytest.fixture(scope="module")
def plant(fmus) -> Path:
    return Path(fmus["plant"])


@pytest.fixture(scope="module")
def stateless_plant(plant, tmp_path_factory) -> Path:
    """The plant FMU as a vendor might ship it: canGetAndSetFMUstate="false"."""
    out = tmp_path_factory.mktemp("vendor") / "plant_nostate.fmu"
    with zipfile.ZipFile(plant) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'canGetAndSetFMUstate="true"', b'canGetAndSetFMUstate="false"')
                data = data.replace(b'canSerializeFMUstate="true"', b'canSerializeFMUstate="false"')
            dst.writestr(item, data)
    return out


@pytest.mark.parametrize("method", ["logm", "richardson"])
@pytest.mark.parametrize("name", ["rest", "wind", "vc"])
def test_fmu_and_exact_linearizations_agree(plant, points, twin, name, method):
    """Acceptance: relative difference <= 1e-6 on A and B (measured: logm 2.8e-9 on A, the
    RK4 error (h_sub |lambda|)^4 / 120 at h_sub = 1 ms; Richardson 1.1e-10; B below 1e-10)."""
    op = points[name]
    A, B = exact_matrices(twin, op)
    lin = fmu_linearization(plant, op, parameters=FD[method], method=method)
    assert lin.state_io == "get/set FMU state"
    assert rel_diff(lin.A, A) <= 1e-6
    assert rel_diff(lin.B, B[:, :3]) <= 1e-6
    big = np.abs(A) > 1e-6 * np.abs(A).max()  # entrywise, where the entry is not ~0
    assert np.max(np.abs(lin.A - A)[big] / np.abs(A)[big]) <= 1e-6
    assert np.abs(lin.f0).max() < 1e-9  # the base point is an equilibrium


def test_fmu_linearization_with_disturbance_inputs(plant, points, twin):
    op = points["wind"]
    names = ["F_x", "F_wind_platform[1]", "F_wind_load[2]", "a_suspension[1]"]
    lin = fmu_linearization(plant, op, inputs=names, parameters=FD["logm"])
    _, B = exact_matrices(twin, op)
    assert lin.sys.input_labels == names
    assert rel_diff(lin.B, B[:, [0, 3, 7, 9]]) <= 1e-6


def test_fmu_without_state_get_set_falls_back_with_a_message(stateless_plant, points, twin):
    op = points["vc"]
    with pytest.warns(FmuStateWarning, match="canGetAndSetFMUstate is false.*re-initializes"):
        lin = fmu_linearization(stateless_plant, op, parameters=FD["logm"])
    assert lin.state_io == "re-initialization"
    A, B = exact_matrices(twin, op)
    assert rel_diff(lin.A, A) <= 1e-6 and rel_diff(lin.B, B[:, :3]) <= 1e-6


def test_missing_start_values_are_listed(plant):
    with pytest.raises(errors.FmuError, match=r"no start value 'x0\[1\]'.*no input 'F_q'"):
        fmu_linearization(plant, inputs=["F_q"], start_names=[f"x0[{i}]" for i in range(1, 15)])


def test_start_name_convention():
    assert start_name("q[3]") == "q_start[3]"
    assert start_name("qd[7]") == "qd_start[7]"
    assert start_name("theta") == "theta_start"
