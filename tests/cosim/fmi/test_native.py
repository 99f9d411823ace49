"""The engine's native helpers: compiled once into the per-user cache (or ``$SLUNGLOAD_BUILD_DIR/native``),
saying so on stderr, silent when warm."""

from __future__ import annotations

import re

import pytest

from cosim.fmi import native


@pytest.fixture()
def fresh(monkeypatch):
    """No helper loaded in this process yet."""
    monkeypatch.setattr(native, "_LOADED", {})


def test_slungload_build_dir_wins(monkeypatch, tmp_path):
    monkeypatch.setenv("SLUNGLOAD_BUILD_DIR", str(tmp_path / "b"))
    assert native.cache_dir() == (tmp_path / "b" / "native").resolve()


def test_the_user_cache_is_keyed_by_version_and_compiler(monkeypatch, tmp_path):
    monkeypatch.delenv("SLUNGLOAD_BUILD_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = native.cache_dir()
    assert folder.parent.parent == tmp_path / "slungload" and folder.name == "native"
    assert re.fullmatch(r"\d[^-]*-[0-9a-f]{12}", folder.parent.name)
    assert native.cache_dir("/no/such/compiler") != folder


def test_a_cold_helper_says_so_and_a_warm_one_is_silent(monkeypatch, tmp_path, fresh, capfd):
    monkeypatch.delenv("SLUNGLOAD_BUILD_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    lib = native.load_helper("fmi2_logger")
    assert lib is not None and hasattr(lib, "cosim_fmi2_logger")
    err = capfd.readouterr().err
    assert re.fullmatch(r"building cosim helper fmi2_logger\.c \.\.\. \d+\.\d s\n", err), err
    (built,) = native.cache_dir().glob("fmi2_logger-*.so")
    mtime = built.stat().st_mtime_ns
    monkeypatch.setattr(native, "_LOADED", {})  # a new process: compiled already
    assert native.load_helper("fmi2_logger") is not None
    assert capfd.readouterr() == ("", "") and built.stat().st_mtime_ns == mtime


def test_unwritable_helper_cache_falls_back_with_a_warning(tmp_path, monkeypatch):
    """The helpers are optional (``load_helper`` returns None with a RuntimeWarning when it cannot
    build one); a cache folder that cannot be created (read-only, or a file in its place: the test
    runs as root, so a file stands for the read-only folder) gives the same fallback, not a bare
    OSError out of the first FMI 2.0 block's set-up."""
    (tmp_path / "native").write_text("not a folder")
    monkeypatch.setenv("SLUNGLOAD_BUILD_DIR", str(tmp_path))
    monkeypatch.delitem(native._LOADED, "fmi2_logger", raising=False)
    with pytest.warns(
        RuntimeWarning, match=r"fmi2_logger\.c cannot be built: its cache folder .*native is not writable"
    ):
        lib = native.load_helper("fmi2_logger")
    assert lib is None
