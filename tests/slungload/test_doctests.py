"""The runnable examples in the docstrings of every slungload module, subpackages included."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import slungload

MODULES = ["slungload"] + sorted(m.name for m in pkgutil.walk_packages(slungload.__path__, "slungload."))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.IGNORE_EXCEPTION_DETAIL | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


@pytest.mark.parametrize("name", MODULES)
def test_module_declares_all_and_one_line_summary(name):
    module = importlib.import_module(name)
    assert isinstance(getattr(module, "__all__", None), list), f"{name} has no __all__"
    assert module.__doc__ and module.__doc__.strip().splitlines()[0].endswith("."), name
