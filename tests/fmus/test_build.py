"""The FMU build: sources inside, skipped when unchanged, compiler errors surfaced whole; the
FMI 2.0 and 3.0 builds of one FMU link the same model objects."""

from __future__ import annotations

import re
import zipfile

import pytest

from fmus import build
from fmus.contract import OSP_MODEL_DESCRIPTION


@pytest.mark.parametrize("spec", build.FMUS, ids=lambda s: s.name)
def test_fmu_carries_sources_and_binary(spec, fmus):
    names = zipfile.ZipFile(fmus[spec.name]).namelist()
    assert "modelDescription.xml" in names
    assert f"binaries/linux64/{spec.contract().model_identifier}.so" in names
    for src in (
        "sources/fmi2_cs.c",
        "sources/fmu_core.c",
        "sources/model_variables.c",
        "sources/fmi2Functions.h",
        *(f"sources/{s.rsplit('/', 1)[-1]}" for s in spec.sources),
    ):
        assert src in names
    assert not any("fmi3" in n for n in names)


@pytest.mark.parametrize("spec", build.FMUS, ids=lambda s: s.name)
def test_fmi3_fmu_carries_its_build_description(spec, fmus3):
    """binaries/<platform tuple>/, the sources listed in sources/buildDescription.xml, no FMI
    headers (FMI 3.0: the importer's own are used to compile the sources)."""
    zf = zipfile.ZipFile(fmus3[spec.name])
    names = zf.namelist()
    assert fmus3[spec.name].parent.name == "fmi3"
    assert f"binaries/x86_64-linux/{spec.contract().model_identifier}.so" in names
    listed = re.findall(r'<SourceFile name="([^"]+)"/>', zf.read("sources/buildDescription.xml").decode())
    assert sorted(listed) == sorted(n[8:] for n in names if n.startswith("sources/") and n.endswith(".c"))
    assert {"fmi3_cs.c", "fmi3_refused.c", "fmu_core.c"} <= set(listed) and "fmi2_cs.c" not in listed
    assert not any(re.match(r"sources/fmi\d(Functions|FunctionTypes|PlatformTypes)\.h$", n) for n in names)


@pytest.mark.parametrize("spec", build.FMUS, ids=lambda s: s.name)
def test_rebuild_is_skipped_when_unchanged(spec, fmus, build_dir):
    before = fmus[spec.name].stat().st_mtime_ns
    assert build.build_fmu(spec, build_dir) == fmus[spec.name]
    assert fmus[spec.name].stat().st_mtime_ns == before


@pytest.mark.parametrize("spec", build.FMUS, ids=lambda s: s.name)
def test_build_is_reproducible(spec, tmp_path, fmus, fmus3):
    """A fresh build of both versions (the model compiled once, in that order) gives the
    session's bytes; the FMI 3.0 build compiles no model object again."""
    other = build.build_fmu(spec, tmp_path)
    assert other.read_bytes() == fmus[spec.name].read_bytes()
    objects = sorted((tmp_path / "obj").rglob("*.o"))
    before = [o.stat().st_mtime_ns for o in objects]
    assert build.build_fmu(spec, tmp_path, fmi=3).read_bytes() == fmus3[spec.name].read_bytes()
    assert sorted((tmp_path / "obj").rglob("*.o")) == objects
    assert [o.stat().st_mtime_ns for o in objects] == before


@pytest.mark.parametrize("fmi", build.FMI_VERSIONS)
@pytest.mark.parametrize("name", ["plant", "actuator_planar6"])
def test_linked_objects_equal_one_compile_of_the_shipped_sources(name, fmi, fmus, fmus3, tmp_path):
    """The binary is what one gcc call over the FMU's own sources gives (FMI 2.0: the build
    before the shared objects; FMI 3.0: the files and definition its buildDescription lists,
    with the importer's FMI headers)."""
    path = (fmus if fmi == 2 else fmus3)[name]
    with zipfile.ZipFile(path) as zf:
        zf.extractall(tmp_path)
    src = tmp_path / "sources"
    if fmi == 3:
        description = (src / "buildDescription.xml").read_text()
        sources = [src / n for n in re.findall(r'<SourceFile name="([^"]+)"/>', description)]
        assert '<PreprocessorDefinition name="_POSIX_C_SOURCE" value="200809L"/>' in description
    else:
        sources = list(src.glob("*.c"))
    again = tmp_path / "again.so"
    build._compile(sorted(sources), [src, build._fmi_headers()], again, name)
    binary = next((tmp_path / "binaries").rglob("*.so"))
    assert again.read_bytes() == binary.read_bytes()


@pytest.mark.parametrize("spec", build.FMUS, ids=lambda s: s.name)
def test_osp_description_is_inside_and_beside_the_fmu(spec, fmus, fmus3):
    """An FMU whose contract declares OSP groups carries their description in extra/ and has a
    copy beside it named as libcosim looks for it; an FMU without carries none."""
    contract = spec.contract()
    for path in (fmus[spec.name], fmus3[spec.name]):
        names = zipfile.ZipFile(path).namelist()
        beside = path.parent / contract.osp_file_name()
        if contract.osp:
            assert zipfile.ZipFile(path).read(OSP_MODEL_DESCRIPTION).decode() == contract.osp_model_description()
            assert beside.read_text() == contract.osp_model_description()
        else:
            assert not any(n.startswith("extra/") for n in names) and not beside.exists()
    assert any(s.contract().osp for s in build.FMUS)


def test_a_lost_osp_copy_is_rebuilt(tmp_path):
    spec = next(s for s in build.FMUS if s.contract().osp)
    path = build.build_fmu(spec, tmp_path)
    beside = path.parent / spec.contract().osp_file_name()
    beside.unlink()
    assert build.build_fmu(spec, tmp_path) == path and beside.read_text() == spec.contract().osp_model_description()


def test_fmi_version_is_checked(tmp_path):
    with pytest.raises(build.BuildError, match="FMI version 4: one of 2, 3 expected"):
        build.build_fmu(build.FMUS[0], tmp_path, fmi=4)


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
