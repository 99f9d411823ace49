"""The FMU build: sources inside, skipped when unchanged, compiler errors surfaced whole."""

from __future__ import annotations

import zipfile

import pytest

from fmus import build


def test_fmu_carries_sources_and_binary(fmus):
    names = zipfile.ZipFile(fmus["plant"]).namelist()
    assert "modelDescription.xml" in names
    assert "binaries/linux64/plant.so" in names
    for src in ("sources/fmi2_cs.c", "sources/plant.c", "sources/plant_model.c",
                "sources/model_variables.c", "sources/fmi2Functions.h"):
        assert src in names


def test_rebuild_is_skipped_when_unchanged(fmus, build_dir):
    before = fmus["plant"].stat().st_mtime_ns
    assert build.build_fmu(build.FMUS[0], build_dir) == fmus["plant"]
    assert fmus["plant"].stat().st_mtime_ns == before


def test_build_is_reproducible(tmp_path, fmus):
    other = build.build_fmu(build.FMUS[0], tmp_path)
    assert other.read_bytes() == fmus["plant"].read_bytes()


def test_compiler_error_carries_the_log(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("int f(void) { return undeclared; }\n")
    with pytest.raises(build.BuildError, match="undeclared"):
        build._compile([bad], [tmp_path], tmp_path / "bad.so", "bad")
