"""Contracts render one table into the XML and the C header consistently."""

from __future__ import annotations

import re

import pytest
from fmpy.model_description import read_model_description

from fmus.build import FMUS


@pytest.mark.parametrize("spec", FMUS, ids=lambda s: s.name)
def test_xml_and_c_enum_agree(spec, fmus):
    contract = spec.contract()
    md = read_model_description(str(fmus[spec.name]))
    enum = dict(re.findall(r"VR_(\w+) = (\d+),", contract.c_header()))
    assert len(md.modelVariables) == len(enum)
    for var in md.modelVariables:
        key = var.name.replace("[", "_").replace("]", "")
        assert int(enum[key]) == var.valueReference
    assert md.guid == contract.token()


@pytest.mark.parametrize("spec", FMUS, ids=lambda s: s.name)
def test_token_is_reproducible(spec):
    assert spec.contract().token() == spec.contract().token()
