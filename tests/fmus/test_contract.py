"""Contracts render one table into the XML and the C header consistently."""

from __future__ import annotations

import re

import pytest
from fmpy.model_description import read_model_description

from fmus.build import FMUS
from fmus.contract import Contract, OspGroup, Var, c_identifier


@pytest.mark.parametrize("spec", FMUS, ids=lambda s: s.name)
def test_xml_and_c_enum_agree(spec, fmus):
    contract = spec.contract()
    md = read_model_description(str(fmus[spec.name]))
    enum = dict(re.findall(r"VR_(\w+) = (\d+),", contract.c_header()))
    assert len(md.modelVariables) == len(enum)
    for var in md.modelVariables:
        assert int(enum[c_identifier(var.name)]) == var.valueReference
    assert md.guid == contract.token()


@pytest.mark.parametrize("spec", FMUS, ids=lambda s: s.name)
def test_token_is_reproducible(spec):
    assert spec.contract().token() == spec.contract().token()


def _matrix_contract():
    return Contract(
        "mx",
        "mx",
        "2-D array test",
        (
            Var("A", "Real", "parameter", "matrix", ((1, 2, 3), (4, 5, 6)), size=(2, 3)),
            Var("v", "Real", "output", "vector", size=2),
        ),
        constants=(("MX_ROWS", 2), ("MX_MAP", (0, 2))),
    )


def test_matrix_is_row_major_in_names_struct_and_defaults():
    c = _matrix_contract()
    assert [name for _, _, _, name in c.scalars()] == [
        "A[1,1]",
        "A[1,2]",
        "A[1,3]",
        "A[2,1]",
        "A[2,2]",
        "A[2,3]",
        "v[1]",
        "v[2]",
    ]
    header, source = c.c_header(), c.c_source()
    assert "double A[2][3];" in header and "VR_A_2_1 = 3," in header
    assert "#define MX_ROWS 2" in header and "#define MX_MAP {0, 2}" in header
    assert "m->A[1][0] = 4.0;" in source
    assert ('{"A[2,1]", 3, VAR_REAL, CAUS_PARAMETER, 0, offsetof(ModelData, A) + sizeof(double) * 3') in source
    assert 'name="A[1,3]" valueReference="2"' in c.model_description()


def test_matrix_start_values_flat_or_nested():
    nested = Var("A", "Real", "parameter", "m", ((1, 2), (3, 4)), size=(2, 2))
    flat = Var("A", "Real", "parameter", "m", (1, 2, 3, 4), size=(2, 2))
    assert nested.starts() == flat.starts() == [1, 2, 3, 4]
    with pytest.raises(ValueError, match="rows of 2 start values expected"):
        Var("A", "Real", "parameter", "m", ((1, 2, 3), (4, 5, 6)), size=(2, 2)).starts()
    with pytest.raises(ValueError, match="size must be"):
        Var("A", "Real", "parameter", "m", size=(2, 0))


def test_fmi3_description_keeps_the_value_references():
    c = _matrix_contract()
    xml = c.model_description_fmi3()
    assert '<Float64 name="A[2,1]" valueReference="3" causality="parameter"' in xml
    assert ('<Float64 name="time" valueReference="8" causality="independent" variability="continuous" unit="s"') in xml
    assert f'instantiationToken="{c.token()}"' in xml and 'hasEventMode="false"' in xml
    assert xml.count("<Output ") == xml.count("<InitialUnknown ") == 2
    assert '<Output valueReference="6" dependencies=""/>' in xml


def test_fmi3_refuses_a_variable_named_time():
    c = Contract("t", "t", "time clash", (Var("time", "Real", "output", "a clock"),))
    with pytest.raises(ValueError, match="'time' is FMI 3.0's independent variable"):
        c.model_description_fmi3()


def _port_contract(*extra, osp=None):
    """A bond-graph port: effort p.e in (N), flow p.f out (m/s)."""
    return Contract(
        "port",
        "port",
        "port test",
        (
            Var("p.e", "Real", "input", "effort", 0.0, "N", size=3),
            Var("p.f", "Real", "output", "flow", unit="m/s", size=3),
            *extra,
        ),
        osp=(OspGroup("tip", effort="p.e", flow="p.f"),) if osp is None else osp,
    )


def test_structured_names_keep_their_dots_in_fmi_and_lose_them_in_c():
    c = _port_contract()
    header, source = c.c_header(), c.c_source()
    assert "double p_e[3];" in header and "VR_p_e_2 = 1," in header and "VR_p_f_1 = 3," in header
    assert '{"p.e[2]", 1, VAR_REAL, CAUS_INPUT, 0, offsetof(ModelData, p_e) + sizeof(double) * 1' in source
    assert "m->p_e[2] = 0.0;" in source
    assert 'name="p.f[3]" valueReference="5"' in c.model_description()
    assert 'name="p.e[1]" valueReference="0"' in c.model_description_fmi3()


@pytest.mark.parametrize("name", ["p..e", "p.e[1]", "1p", "p-e", ".e", "p.", ""])
def test_a_name_is_identifiers_joined_by_dots(name):
    with pytest.raises(ValueError, match="C identifiers joined by dots"):
        Var(name, "Real", "input", "x")


def test_two_names_of_one_c_field_are_refused():
    with pytest.raises(ValueError, match="two fields of ModelData are named 'p_e'"):
        _port_contract(Var("p_e", "Real", "input", "clash", 0.0, "N"))


def test_osp_description_lists_each_scalar_with_its_unit():
    xml = _port_contract().osp_model_description()
    assert xml.startswith('<?xml version="1.0" encoding="UTF-8"?>\n<OspModelDescription ')
    assert '<Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>' in xml
    assert '<LinearMechanicalPort name="tip">' in xml and '<Force name="tip_force">' in xml
    assert '<LinearVelocity name="tip_linear_velocity">' in xml
    assert xml.index('<Variable ref="p.e[1]" unit="N"/>') < xml.index('<Variable ref="p.e[3]" unit="N"/>')
    assert '<Variable ref="p.f[2]" unit="m/s"/>' in xml
    assert _port_contract(osp=()).osp_model_description() is None


def test_osp_groups_are_checked_and_every_problem_named():
    bad = (
        OspGroup("tip", effort="p.f", flow="p.e"),  # units swapped
        OspGroup("tip", effort="F", flow="gone"),  # name twice, a missing variable, a parameter
        OspGroup("spin", effort="p.e", flow="p.f", kind="RotaryPort"),
    )
    with pytest.raises(ValueError) as err:
        _port_contract(Var("F", "Real", "parameter", "a parameter", 1.0, "N", size=2), osp=bad)
    msg = str(err.value)
    for part in (
        "OSP group 'tip': Force variable 'p.f' has unit 'm/s', 'N' expected",
        "OSP group 'tip': LinearVelocity variable 'p.e' has unit 'N', 'm/s' expected",
        "OSP group name 'tip' is used twice",
        "OSP group 'tip': Force variable 'F' must be a Real input or output, not a Real parameter",
        "OSP group 'tip': LinearVelocity variable 'gone' is not in the contract",
        "OSP group 'spin': kind 'RotaryPort' is not one of ['AngularMechanicalPort', 'LinearMechanicalPort']",
    ):
        assert part in msg
    with pytest.raises(ValueError, match="'p.e' and 'v' must be one input and one output, not input and input"):
        _port_contract(Var("v", "Real", "input", "v", 0.0, "m/s", size=3), osp=(OspGroup("q", "p.e", "v"),))
    with pytest.raises(ValueError, match="'p.e' has 3 elements, 'v' 2"):
        _port_contract(Var("v", "Real", "output", "v", unit="m/s", size=2), osp=(OspGroup("q", "p.e", "v"),))
