"""Session fixtures: every FMU is built once, into a private build folder."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def build_dir(tmp_path_factory):
    """A private build folder for FMUs and twin libraries (nothing outside the test run)."""
    path = tmp_path_factory.mktemp("build")
    old = os.environ.get("SLUNGLOAD_BUILD_DIR")
    os.environ["SLUNGLOAD_BUILD_DIR"] = str(path)
    yield path
    if old is None:
        os.environ.pop("SLUNGLOAD_BUILD_DIR", None)
    else:
        os.environ["SLUNGLOAD_BUILD_DIR"] = old


@pytest.fixture(scope="session")
def fmus(build_dir):
    """name -> path of every FMU of the project, built once per session."""
    from fmus.build import FMUS, build_all

    return {spec.name: path for spec, path in zip(FMUS, build_all(build_dir))}
