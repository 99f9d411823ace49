"""The FMU build: sources inside, skipped when unchanged, compiler errors surfaced whole."""

from __future__ import annotations

import zipfile

import pytest

from fmus import build


@pytest.mark.parametrize("spec", build.FMUS, ids=lambda s: s.name)
def test_fmu_carries_sources_and_binary(spec, fmus):
    names = zipfile.ZipFile(fmus[spec.name]).namelist()
    assert "modelDescription.xml" in names
    assert f"binaries/linux64/{spec.contract().model_identifier}.so" in names
    for src in ("sources/fmi2_cs.c", "sources/model_variables.c", "sources/fmi2Functions.h",
                *(f"sources/{s.rsplit('/', 1)[-1]}" for s in spec.sources)):
        assert src in names


@pytest.mark.parametrize("spec", build.FMUS, ids=lambda s: s.name)
def test_rebuild_is_skipped_when_unchanged(spec, fmus, build_dir):
    before = fmus[spec.name].stat().st_mtime_ns
    assert build.build_fmu(spec, build_dir) == fmus[spec.name]
    assert fmus[spec.name].stat().st_mtime_ns == before


@pytest.mark.parametrize("spec", build.FMUS, ids=lambda s: s.name)
def test_build_is_reproducible(spec, tmp_path, fmus):
    other = build.build_fmu(spec, tmp_path)
    assert other.read_bytes() == fmus[spec.name].read_bytes()


def test_fmus_sharing_a_source_get_their_own_contract():
    specs = {s.name: s for s in build.FMUS}
    planar, omni = specs["actuator_planar6"], specs["actuator_omni8"]
    assert planar.sources == omni.sources
    assert "#define ACT_N_MOTOR 6" in planar.contract().c_header()
    assert "#define ACT_N_MOTOR 8" in omni.contract().c_header()


def test_compiler_error_carries_the_log(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("int f(void) { return undeclared; }\n")
    with pytest.raises(build.BuildError, match="undeclared"):
        build._compile([bad], [tmp_path], tmp_path / "bad.so", "bad")
