"""The crane stand-in FMU: FMI validation, static deflection, free tip oscillation, slewing, the
tip's energy balance, its OSP model description, and a run in OSP libcosim."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.model_description import read_model_description
from fmpy.validation import validate_fmu

from fmus import build
from fmus.contract import OSP_MODEL_DESCRIPTION
from fmus.crane.contract import CONTRACT

SPEC = next(s for s in build.FMUS if s.name == "crane_boom")
K, M, C, R = 1.0e4, 25.0, 50.0, 20.0  # the contract's defaults
F = (3.0, -4.0, -98.1)  # a 10 kg load's weight, and a side pull
XYZ = (1, 2, 3)


@pytest.fixture(scope="module", params=build.FMI_VERSIONS, ids=lambda v: f"fmi{v}")
def crane(request, build_dir) -> Path:
    """The crane FMU of each FMI version (built alone: this module needs no other FMU)."""
    return build.build_fmu(SPEC, build_dir, fmi=request.param)


def _vec(res, name) -> np.ndarray:
    return np.column_stack([res[f"{name}[{i}]"] for i in XYZ])


def _force(prefix, values) -> dict:
    return {f"{prefix}[{i}]": v for i, v in zip(XYZ, values)}


def test_the_defaults_are_the_documented_ones():
    """The docstring's figures: 10 kg deflect the tip by 9.8 mm, at 3.18 Hz, damping ratio 0.05."""
    start = {v.name: v.start for v in CONTRACT.variables}
    assert (start["k_tip"], start["m_tip"], start["c_tip"], start["R_boom"]) == (K, M, C, R)
    assert 10 * 9.81 / K == pytest.approx(9.81e-3)
    assert np.sqrt(K / M) / (2 * np.pi) == pytest.approx(3.183, abs=1e-3)
    assert C / (2 * np.sqrt(K * M)) == pytest.approx(0.05)


def test_validates(crane):
    assert validate_fmu(str(crane)) == []


def test_static_deflection_at_an_equilibrium_start(crane):
    """Started in equilibrium under F (F_static = p.e = F): the tip stays at the origin and its
    deflection is F / k_tip. Measured: 3.6e-16 relative, |x| <= 1.3e-15 m over 5 s (the rounding
    of the boom point's start, centre + R, is all that moves it)."""
    res = simulate_fmu(
        str(crane),
        stop_time=5.0,
        output_interval=1e-3,
        start_values={**_force("F_static", F), **_force("p.e", F)},
        output=[f"{n}[{i}]" for n in ("tip_deflection", "tip_position") for i in XYZ],
    )
    d = _vec(res, "tip_deflection")
    assert np.abs(d - np.array(F) / K).max() <= 1e-12 * np.abs(np.array(F) / K).max()
    assert np.abs(_vec(res, "tip_position")).max() <= 1e-12


def test_static_deflection_after_settling(crane):
    """From undeflected, critically damped (c = 2 sqrt(k m)), the load hung on at t = 0: after 3 s
    the deflection is F / k_tip (measured 3.4e-15 relative; the transient is 60 e^-60 below it)."""
    res = simulate_fmu(
        str(crane),
        stop_time=3.0,
        output_interval=1e-3,
        start_values={**_force("p.e", F), "c_tip": 2 * np.sqrt(K * M)},
        output=[f"tip_deflection[{i}]" for i in XYZ],
    )
    d = _vec(res, "tip_deflection")[-1]
    assert d == pytest.approx(np.array(F) / K, rel=1e-9, abs=0)


def _free_oscillation(crane, n_substeps):
    """Released from the deflection d0 = F_static / k = -98.1 N / k (no force on): the tip's vertical
    deflection and the damped oscillator's exact solution."""
    d0 = F[2] / K
    res = simulate_fmu(
        str(crane),
        stop_time=10.0,
        output_interval=1e-3,
        start_values={"F_static[3]": F[2], "n_substeps": n_substeps},
        output=["tip_deflection[3]"],
    )
    t = res["time"]
    w, z = np.sqrt(K / M), C / (2 * np.sqrt(K * M))
    wd = w * np.sqrt(1 - z * z)
    exact = d0 * np.exp(-z * w * t) * (np.cos(wd * t) + z / np.sqrt(1 - z * z) * np.sin(wd * t))
    return t, res["tip_deflection[3]"], exact, d0


def test_free_oscillation_is_the_damped_oscillator(crane):
    """Frequency sqrt(k/m) sqrt(1 - zeta^2) and decay zeta sqrt(k/m) of the exact solution, over
    10 s (32 periods) at 1 ms: max error 9.8e-9 of d0 with one RK4 substep, 6.1e-10 with two
    (fourth order: 16x); the zero crossings' period is 2 pi / w_d to 1.3e-8 (their linear
    interpolation's own error)."""
    t, d, exact, d0 = _free_oscillation(crane, 1)
    err1 = np.abs(d - exact).max() / abs(d0)
    assert d[0] == d0 and err1 <= 2e-8
    _, d2, exact2, _ = _free_oscillation(crane, 2)
    err2 = np.abs(d2 - exact2).max() / abs(d0)
    assert 14 <= err1 / err2 <= 18, (err1, err2)
    s = np.where(np.diff(np.sign(d)) != 0)[0]
    crossings = t[s] - d[s] * (t[s + 1] - t[s]) / (d[s + 1] - d[s])
    period = 2 * np.mean(np.diff(crossings))
    wd = np.sqrt(K / M) * np.sqrt(1 - (C / (2 * np.sqrt(K * M))) ** 2)
    assert period == pytest.approx(2 * np.pi / wd, rel=5e-8)


def _slewing(crane, omega=0.1, psi0=0.3, force=(20.0, 0.0, -98.1)):
    res = simulate_fmu(
        str(crane),
        stop_time=10.0,
        output_interval=1e-3,
        start_values={"slew_rate": omega, "slew_angle_start": psi0, **_force("p.e", force)},
        output=[f"{n}[{i}]" for n in ("tip_position", "tip_deflection", "p.f") for i in XYZ]
        + ["slew_angle", "E_tip", "W_damper", "W_drive"],
    )
    return res, omega, psi0, np.array(force)


def test_slewing_moves_the_boom_tip_on_its_circle_and_the_tip_follows(crane):
    """At 0.1 rad/s from 0.3 rad, with the load's force on: the slew angle is psi0 + w t (8.8e-14
    rad after 10 s: rounding), the rigid tip point x - deflection is on the circle of radius R
    about the tower (exactly), and p.f, the tip's velocity, follows the boom's R w after the
    start's transient has decayed (measured 6.0e-5 m/s of 2 m/s in the last second: the
    centripetal deflection m R w^2 / k = 0.5 mm turning at w)."""
    res, omega, psi0, _ = _slewing(crane)
    t, psi = res["time"], res["slew_angle"]
    assert np.abs(psi - (psi0 + omega * t)).max() <= 1e-12
    b = _vec(res, "tip_position") - _vec(res, "tip_deflection")
    centre = -R * np.array([np.cos(psi0), np.sin(psi0), 0.0])
    on_circle = centre + R * np.column_stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)])
    assert np.abs(b - on_circle).max() <= 1e-12
    bd = R * omega * np.column_stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)])
    lag = np.linalg.norm(_vec(res, "p.f") - bd, axis=1)
    assert lag[0] == pytest.approx(0.0, abs=1e-15)  # it starts moving with the boom
    assert lag[t > 9.0].max() <= 1e-4 and lag.max() > 0.1  # the transient was there, and died out


def test_energy_balance_of_the_tip(crane):
    """E_tip(t) - E_tip(0) = work of the constant port force (F . x) - W_damper + W_drive, while
    the boom slews: measured residual 1.5e-9 J against 275 J exchanged (the work integrals are
    integrated with the state by RK4)."""
    res, _, _, force = _slewing(crane)
    port = _vec(res, "tip_position") @ force
    residual = res["E_tip"] - res["E_tip"][0] - port + res["W_damper"] - res["W_drive"]
    assert np.abs(port).max() > 100 and res["W_damper"][-1] > 0.1
    assert np.abs(residual).max() <= 1e-10 * np.abs(port).max()


def test_osp_description_names_the_port_with_its_units(crane):
    """The FMU carries the LinearMechanicalPort 'tip' (Force p.e[1..3] in N, an input;
    LinearVelocity p.f[1..3] in m/s, an output), a copy beside it under the name libcosim looks
    for, and every unit it names is defined alike in modelDescription.xml."""
    with zipfile.ZipFile(crane) as zf:
        text = zf.read(OSP_MODEL_DESCRIPTION).decode()
    assert (crane.parent / "slungload.crane_boom_OspModelDescription.xml").read_text() == text
    ns = {"osp": "https://open-simulation-platform.com/OspModelDescription/1.0.0"}
    root = ET.fromstring(text)
    assert root.tag == f"{{{ns['osp']}}}OspModelDescription" and root.get("version") == "1.0"
    (port,) = root.findall("osp:VariableGroups/osp:LinearMechanicalPort", ns)
    assert port.get("name") == "tip"
    md = read_model_description(str(crane))
    variables = {v.name: v for v in md.modelVariables}
    groups = {}
    for element, causality, unit in (("Force", "input", "N"), ("LinearVelocity", "output", "m/s")):
        (group,) = port.findall(f"osp:{element}", ns)
        refs = [(v.get("ref"), v.get("unit")) for v in group.findall("osp:Variable", ns)]
        groups[element] = [r for r, _ in refs]
        for ref, u in refs:
            assert u == unit and variables[ref].unit == unit and variables[ref].causality == causality
    assert groups == {"Force": ["p.e[1]", "p.e[2]", "p.e[3]"], "LinearVelocity": ["p.f[1]", "p.f[2]", "p.f[3]"]}
    fmi_units = {u.name: u.baseUnit for u in md.unitDefinitions}
    for unit in root.findall("osp:UnitDefinitions/osp:Unit", ns):
        base = {k: int(v) for k, v in unit.find("osp:BaseUnit", ns).attrib.items()}
        theirs = fmi_units[unit.get("name")]
        assert base == {k: getattr(theirs, k) for k in base} and all(
            getattr(theirs, k) == 0 for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad") if k not in base
        )


def test_runs_in_libcosim_with_its_osp_description(crane, tmp_path):
    """OSP libcosim loads the FMU through an OspSystemStructure.xml, reading the OSP description
    beside it (a malformed one crashes it: it is parsed), and steps it as fmpy does: 2 s under
    the hanging force, the same deflection to 1e-12 (libcosim's time is integer nanoseconds)."""
    pytest.importorskip("libcosimpy", reason="libcosimpy (OSP libcosim) is not installed: pip install libcosimpy")
    if crane.parent.name == "fmi3":
        pytest.skip("libcosimpy 0.0.6's libcosim refuses FMI 3.0 FMUs ('Unsupported FMI version')")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    shutil.copy(crane, tmp_path / crane.name)
    shutil.copy(crane.parent / CONTRACT.osp_file_name(), tmp_path)
    (tmp_path / "OspSystemStructure.xml").write_text(
        '<?xml version="1.0" encoding="utf-8"?>\n'
        '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">\n'
        "  <StartTime>0.0</StartTime>\n  <BaseStepSize>0.001</BaseStepSize>\n  <Algorithm>fixedStep</Algorithm>\n"
        f'  <Simulators>\n    <Simulator name="crane" source="{crane.name}">\n      <InitialValues>\n'
        f'        <InitialValue variable="p.e[3]"><Real value="{F[2]!r}"/></InitialValue>\n'
        "      </InitialValues>\n    </Simulator>\n  </Simulators>\n</OspSystemStructure>\n"
    )
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_osp_config_file(str(tmp_path))
    idx = ex.slave_index_from_instance_name("crane")
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    theirs = []
    for _ in range(2000):
        assert ex.step()
        theirs.append(obs.last_real_values(idx, [refs["tip_deflection[3]"]])[0])
    ours = simulate_fmu(
        str(crane), stop_time=2.0, output_interval=1e-3, start_values={"p.e[3]": F[2]}, output=["tip_deflection[3]"]
    )["tip_deflection[3]"][1:]
    assert np.ptp(ours) > 5e-3
    assert np.abs(np.array(theirs) - ours).max() <= 1e-12


_GROUPS = """<?xml version="1.0" encoding="utf-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>0.001</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="crane" source="crane_boom.fmu">
      <InitialValues><InitialValue variable="slew_rate"><Real value="0.1"/></InitialValue></InitialValues>
    </Simulator>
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


def test_libcosim_joins_crane_and_plant_by_their_osp_ports(fmus, tmp_path):
    """One VariableGroupConnection of the crane's port 'tip' and the plant's 'suspension' (each
    FMU's OSP description beside it) is the two-way bond: libcosim's fixed step feeds p.e the
    plant's F_suspension and v_suspension the tip's p.f, each one step late, exactly; the plant
    hangs its 6.03 kg on the slewing tip (F_suspension = (0, 0, -6.03 * 9.81) N at the start)."""
    pytest.importorskip("libcosimpy", reason="libcosimpy (OSP libcosim) is not installed: pip install libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from fmus.plant.contract import CONTRACT as PLANT

    for name, contract in (("crane_boom", CONTRACT), ("plant", PLANT)):
        shutil.copy(fmus[name], tmp_path)
        shutil.copy(fmus[name].parent / contract.osp_file_name(), tmp_path)
    (tmp_path / "OspSystemStructure.xml").write_text(_GROUPS)
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_osp_config_file(str(tmp_path))
    crane, plant = (ex.slave_index_from_instance_name(n) for n in ("crane", "plant"))
    rc = {v.name.decode(): v.reference for v in ex.slave_variables(crane)}
    rp = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    rows = []
    for _ in range(2000):
        assert ex.step()
        rows.append(
            obs.last_real_values(crane, [rc[f"{n}[{i}]"] for n in ("p.e", "p.f") for i in XYZ])
            + obs.last_real_values(plant, [rp[f"{n}[{i}]"] for n in ("F_suspension", "v_suspension") for i in XYZ])
        )
    a = np.array(rows)
    p_e, p_f, f_susp, v_susp = a[:, 0:3], a[:, 3:6], a[:, 6:9], a[:, 9:12]
    assert np.array_equal(p_e[1:], f_susp[:-1]) and np.array_equal(v_susp[1:], p_f[:-1])
    assert p_e[0] == pytest.approx([0.0, 0.0, -6.03 * 9.81], abs=1e-9)
    assert np.ptp(p_e[:, 0]) > 0.1 and np.ptp(v_susp[:, 0]) > 0.1  # the slewing swings the load
