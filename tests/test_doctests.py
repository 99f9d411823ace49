"""The runnable examples in the docstrings of every module (cosim, slungload, controllers); summaries and __all__."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import controllers
import cosim
import slungload

MODULES = [p.__name__ for p in (cosim, slungload, controllers)] + sorted(
    m.name for p in (cosim, slungload, controllers) for m in pkgutil.walk_packages(p.__path__, f"{p.__name__}.")
)
FLAGS = doctest.ELLIPSIS | doctest.IGNORE_EXCEPTION_DETAIL | doctest.NORMALIZE_WHITESPACE


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=FLAGS)
    assert result.failed == 0


@pytest.mark.parametrize("name", MODULES)
def test_module_declares_all_and_one_line_summary(name):
    module = importlib.import_module(name)
    assert isinstance(getattr(module, "__all__", None), list), f"{name} has no __all__"
    assert module.__doc__ and module.__doc__.strip().splitlines()[0].endswith("."), name
