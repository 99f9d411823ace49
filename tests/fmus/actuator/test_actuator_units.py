"""Every port of our FMUs declares its unit: the actuators' wrench element by element (FMI 2.0 and 3.0)."""

from __future__ import annotations

import pytest
from fmpy import read_model_description

from cosim.fmi.ports import is_conversion
from cosim.run import cli
from fmus.contract import Var

WRENCH = {"1": "N", "2": "N", "3": "N.m"}
HELD = {"1": "N", "2": "N.m", "3": "N.m"}  # omni8's u_held = [F_z tau_x tau_y]


def _units(path):
    md = read_model_description(str(path))
    return {v.name: v.unit for v in md.modelVariables}, {u.name for u in md.unitDefinitions}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", ["actuator_planar6", "actuator_omni8"])
def test_the_actuators_wrench_ports_declare_their_units(name, fmi, fmus, fmus3):
    units, defined = _units((fmus if fmi == 2 else fmus3)[name])
    ports = ["u_cmd", "u"] + (["u_held"] if name == "actuator_omni8" else [])
    for port in ports:
        want = HELD if port == "u_held" else WRENCH
        assert {i: units[f"{port}[{i}]"] for i in want} == want, port
    assert {"N", "N.m"} <= defined


@pytest.mark.parametrize(
    "name", ["plant", "actuator_planar6", "actuator_omni8", "estimator", "crane_boom", "controller"]
)
def test_every_real_port_of_our_fmus_has_a_unit(name, fmus):
    """Inputs and outputs; the exceptions are the paper's unitless motor command (eq 9) and what
    is made of it, and the controller's saturated flag (a number standing for a Boolean)."""
    md = read_model_description(str(fmus[name]))
    unitless = {
        v.name.partition("[")[0]
        for v in md.modelVariables
        if v.type == "Real" and v.causality in ("input", "output") and not v.unit
    }
    assert unitless <= {"omega_motor", "E_metric", "saturated"}, unitless


def test_a_var_takes_one_unit_per_element():
    with pytest.raises(ValueError, match="3 units expected"):
        Var("u", "Real", "output", "wrench", unit=("N", "N"), size=3)
    with pytest.raises(ValueError, match="not in UNITS"):
        Var("u", "Real", "output", "wrench", unit=("N", "N", "furlong"), size=3)


def test_the_default_run_prints_no_unit_notes_and_verbose_shows_the_rest(tmp_path, capsys):
    sc = tmp_path / "short.yaml"
    sc.write_text(
        "name: short\nsimulation: {duration: 0.2, step: 0.001}\n"
        "initial_state: {q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]}\n"
        "controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}\nlogging: {rate: 50}\n"
    )
    assert cli.main(["run", str(sc), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "no unit" not in out and "set-up" not in out, out
    # a note on a port without unit is quiet unless --verbose; a conversion is always printed
    lines = ["a.T -> b.T: degC -> K, factor 1, offset 273.15", "a.u[*] -> b.F: no unit -> N, no conversion (3 wires)"]
    assert [is_conversion(x) for x in lines] == [True, False]
    cli._print_setup(lines, verbose=False)
    quiet = capsys.readouterr().out
    assert "degC -> K" in quiet and "no unit -> N" not in quiet and "1 more note(s)" in quiet
    cli._print_setup(lines, verbose=True)
    assert "no unit -> N, no conversion" in capsys.readouterr().out
