"""review4: failing test: a native helper's cache folder that cannot be written crashes instead of falling back."""

import pytest

import cosim.native as native

__all__: list[str] = []


def test_unwritable_helper_cache_falls_back_with_a_warning(tmp_path, monkeypatch):
    """The helpers are optional (``load_helper`` returns None with a RuntimeWarning when it cannot
    build one); a cache folder that cannot be created (read-only, or a file in its place: the test
    runs as root, so a file stands for the read-only folder) must give the same fallback, not a
    bare OSError out of the first FMI 2.0 block's set-up."""
    (tmp_path / "native").write_text("not a folder")
    monkeypatch.setenv("SLUNGLOAD_BUILD_DIR", str(tmp_path))
    monkeypatch.delitem(native._LOADED, "fmi2_logger", raising=False)
    with pytest.warns(RuntimeWarning, match="fmi2_logger"):
        lib = native.load_helper("fmi2_logger")
    assert lib is None
