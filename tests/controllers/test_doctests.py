"""The runnable examples in the docstrings of every controllers module; summaries and __all__."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import controllers

MODULES = ["controllers"] + sorted(m.name for m in pkgutil.iter_modules(controllers.__path__,
                                                                         "controllers."))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0


@pytest.mark.parametrize("name", MODULES)
def test_module_declares_all_and_one_line_summary(name):
    module = importlib.import_module(name)
    assert isinstance(getattr(module, "__all__", None), list), f"{name} has no __all__"
    assert module.__doc__ and module.__doc__.strip().splitlines()[0].endswith("."), name
