"""Contracts render one table into the XML and the C header consistently."""

from __future__ import annotations

import re

import pytest
from fmpy.model_description import read_model_description

from fmus.build import FMUS
from fmus.contract import Contract, Var, c_identifier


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
