"""Our crane stand-in and plant joined by one OSP VariableGroupConnection, run by our master: the
ports pair up both ways, the bond is measured, and the tip sags under the hanging system."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from cosim.run.runner import run_scenario
from cosim.ssp.osp import load_osp
from fmus.crane.contract import CONTRACT as CRANE
from fmus.plant.contract import CONTRACT as PLANT

SYSTEM = """<?xml version="1.0" encoding="utf-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <EndTime>4.0</EndTime>
  <BaseStepSize>0.001</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="crane" source="crane_boom.fmu"/>
    <Simulator name="plant" source="plant.fmu">
      <InitialValues><InitialValue variable="suspension_input"><Integer value="1"/></InitialValue></InitialValues>
    </Simulator>
  </Simulators>
  <Connections>
    <VariableGroupConnection>
      <VariableGroup simulator="crane" name="tip"/>
      <VariableGroup simulator="plant" name="suspension"/>
    </VariableGroupConnection>
  </Connections>
</OspSystemStructure>
"""


@pytest.fixture
def folder(fmus, tmp_path):
    for name, contract in (("crane_boom", CRANE), ("plant", PLANT)):
        shutil.copy(fmus[name], tmp_path)
        shutil.copy(fmus[name].parent / contract.osp_file_name(), tmp_path)
    (tmp_path / "OspSystemStructure.xml").write_text(SYSTEM)
    return tmp_path


def test_the_group_connection_pairs_force_and_velocity_both_ways(folder):
    osp = load_osp(folder / "OspSystemStructure.xml")
    pairs = {(c.start_element, c.start_connector, c.end_element, c.end_connector) for c in osp.connections}
    assert pairs == {("plant", f"F_suspension[{i}]", "crane", f"p.e[{i}]") for i in (1, 2, 3)} | {
        ("crane", f"p.f[{i}]", "plant", f"v_suspension[{i}]") for i in (1, 2, 3)
    }
    # the plant outputs the force: it is side a of the bond
    (bond,) = osp.bonds.values()
    assert bond == {
        "a": {"effort": "plant.F_suspension", "flow": "plant.v_suspension"},
        "b": {"effort": "crane.p.e", "flow": "crane.p.f"},
    }


def test_the_osp_system_runs_with_its_bond_measured_and_the_tip_sagging(folder, tmp_path):
    """4 s from rest, the tip released undeflected under the 59.154 N hanging system: it rings at
    3.2 Hz (damping ratio 0.05) about the static sag m_total g / k_tip = 5.915 mm; the bond's
    residual is small against the energy exchanged (measured: sag -10.98 mm at most, -5.901 mm mean
    over the last second; residual -0.0062 J of 4.47 J exchanged, -1.4e-3)."""
    out = tmp_path / "out"
    outcome = run_scenario(folder / "OspSystemStructure.xml", out, plots=False)
    assert outcome.kpis["status"] == "ok"
    r = outcome.result
    sag = r["crane.tip_deflection[3]"]
    static = -6.03 * 9.81 / 1e4
    assert sag.min() < 1.5 * static  # the overshoot of an undeflected release
    tail = sag[r.time > 3.0]
    assert abs(tail.mean() - static) < 0.01 * abs(static)  # ringing about the static sag
    (bond,) = json.loads((out / "kpis.json").read_text())["bonds"].values()
    assert bond["exchanged_J"] > 0.05
    assert abs(bond["residual_relative"]) < 3e-3
    np.testing.assert_allclose(r["plant.F_suspension[3]"][0], -6.03 * 9.81, rtol=1e-12)
