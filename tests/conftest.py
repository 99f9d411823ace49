"""Session fixtures: every FMU is built once, into a private build folder."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

import pytest


def pytest_configure(config):
    """The engine finds the application's built-ins through the installed entry points: an
    installation older than them (``pip install -e .`` before they were declared) is named."""
    from importlib import metadata

    if not any(ep.name == "slungload" for ep in metadata.entry_points(group="cosim.kpis")):
        raise pytest.UsageError(
            "the installed slungload metadata declares no entry points of the application "
            "(group 'cosim.kpis'): reinstall it (pip install -e .)"
        )


@contextlib.contextmanager
def registries_restored() -> Iterator[None]:
    """The engine's in-process registries (controllers, KPI sets, signal block types) as they were
    on entry, whatever the body registered or replaced: a name a test registers is gone after it.

    Registrations a test module makes at import (``register_block_type("stop_at", ...)``) happen
    at collection, before any test, and so are kept.
    """
    from cosim.observe import kpi
    from cosim.scenario import registry, signals

    tables: list[dict] = [registry._REGISTRY, kpi._KPIS, signals._TYPES]
    saved = [dict(t) for t in tables]
    try:
        yield
    finally:
        for table, before in zip(tables, saved, strict=True):
            table.clear()
            table.update(before)


@pytest.fixture(autouse=True)
def _restore_registries() -> Iterator[None]:
    """Every test leaves the engine's registries as it found them (:func:`registries_restored`)."""
    with registries_restored():
        yield


@pytest.fixture(scope="session", autouse=True)
def build_dir(tmp_path_factory):
    """A private build folder for FMUs and twin libraries (nothing outside the test run).

    ``$SLUNGLOAD_TEST_BUILD_DIR`` names a persistent one instead, for a developer who reruns
    tests often: the build skips what is unchanged (one test session at a time per folder).
    """
    keep = os.environ.get("SLUNGLOAD_TEST_BUILD_DIR")
    if keep:
        path = Path(keep).resolve()
        path.mkdir(parents=True, exist_ok=True)
    else:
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


@pytest.fixture(scope="session")
def plant_fmu(fmus: dict[str, Path]) -> Path:
    """The project's plant FMU, built once per session by the top-level ``fmus`` fixture."""
    return Path(fmus["plant"])


@pytest.fixture(scope="session")
def fmus3(build_dir, fmus):
    """name -> path of the FMI 3.0 build of every FMU (after the FMI 2.0 one, whose model
    objects it links: only the API file is compiled again)."""
    from fmus.build import FMUS, build_all

    return {spec.name: path for spec, path in zip(FMUS, build_all(build_dir, fmi=(3,)))}
