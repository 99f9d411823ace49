"""review4: failing test: a build folder that cannot be written escapes as a bare OSError (a traceback from `slungload run`)."""

import pytest

from cosim import errors
from slungload.defaults import project_fmu

__all__: list[str] = []


def test_unwritable_build_folder_is_an_fmu_error_naming_it(tmp_path, monkeypatch):
    """``$SLUNGLOAD_BUILD_DIR`` (or the per-user cache) that cannot take a build: the FMU is not
    there yet, so it must be built, and the failure must be the documented FmuError (a
    CosimError, which the CLI reports as one line) naming the folder. A regular file stands for
    the read-only folder (the tests run as root, which ignores permission bits)."""
    blocked = tmp_path / "cache"
    blocked.write_text("not a folder")
    monkeypatch.setenv("SLUNGLOAD_BUILD_DIR", str(blocked))
    with pytest.raises(errors.FmuError, match="cache"):
        project_fmu("plant")
