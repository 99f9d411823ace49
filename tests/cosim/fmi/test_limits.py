"""Limits on what an input may cost: archives (size, ratio, entries, a lying header), models
(variables, FMI 3.0 array elements) and sweeps (grid points, samples, draws), each a clear error
before anything is extracted, built or allocated, naming the file, the key and the limit."""

from __future__ import annotations

import struct
import time
import zipfile
from pathlib import Path

import pytest

from cosim import errors
from cosim.fmi import file as fmu_file
from cosim.fmi.file import check_archive_size, extract_fmu, inspect_fmu, variable_shape
from cosim.limits import limit
from cosim.sweep.spec import parse_sweep

# -- archives ----------------------------------------------------------------------------------


def _forge_declared_size(path: Path, member: str, size: int) -> None:
    """Rewrite the uncompressed size the central directory declares for ``member`` (the bytes
    stay as they are): what a hostile archive does to look small, or huge, without being so."""
    data = bytearray(path.read_bytes())
    name = member.encode()
    at = 0
    while (at := data.find(b"PK\x01\x02", at)) >= 0:
        n = struct.unpack_from("<H", data, at + 28)[0]
        if bytes(data[at + 46 : at + 46 + n]) == name:
            struct.pack_into("<I", data, at + 24, size)
            path.write_bytes(bytes(data))
            return
        at += 4
    raise AssertionError(f"{member} not in {path}")


def _deflated(path: Path, member: str, data: bytes) -> Path:
    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(member, data)
    return path


def test_an_archive_declaring_3_gib_is_refused_before_extraction(make_fmu, tmp_path):
    # 1 kB of bytes that claim 3 GiB: refused from the central directory alone, nothing written
    p = make_fmu(entries={"resources/table.bin": b"\0" * 1000})
    _forge_declared_size(p, "resources/table.bin", 3 * 1024**3)
    with pytest.raises(errors.FmuError) as info:
        inspect_fmu(p)
    assert info.value.message == f"{p}: the archive would extract too much"
    declared = sum(zi.file_size for zi in zipfile.ZipFile(p).infolist())
    assert declared > 3 * 1024**3
    assert info.value.problems[0] == (
        f"it declares {declared} bytes uncompressed, more than 2147483648, the limit "
        "cosim.fmi.file.MAX_ARCHIVE_BYTES (raise it with SLUNGLOAD_MAX_ARCHIVE_BYTES)"
    )
    assert "the limit cosim.fmi.file.MAX_ARCHIVE_RATIO" in info.value.problems[1]


def test_a_zip_bomb_is_refused_by_its_ratio(make_fmu):
    # 80 MiB of zeros deflate to 80 kB (ratio ~1000): past RATIO_FLOOR_BYTES and MAX_ARCHIVE_RATIO
    p = _deflated(make_fmu(), "resources/zeros.bin", b"\0" * (80 * 1024**2))
    assert p.stat().st_size < 1024**2
    with pytest.raises(errors.FmuError) as info:
        inspect_fmu(p)
    (problem,) = info.value.problems
    assert "times its compressed size, more than 100, the limit cosim.fmi.file.MAX_ARCHIVE_RATIO" in problem


def test_the_ratio_limit_is_raised_through_the_environment(make_fmu, monkeypatch):
    p = _deflated(make_fmu(), "resources/zeros.bin", b"\0" * (80 * 1024**2))
    monkeypatch.setenv("SLUNGLOAD_MAX_ARCHIVE_RATIO", "1e4")
    assert inspect_fmu(p).description.modelName == "tiny"


def test_a_small_compressible_archive_is_not_held_to_the_ratio(make_fmu, tmp_path):
    # 4 MiB of zeros: ratio ~1000 but below RATIO_FLOOR_BYTES, so harmless and accepted
    p = _deflated(make_fmu(), "resources/zeros.bin", b"\0" * (4 * 1024**2))
    extract_fmu(inspect_fmu(p), tmp_path / "x")
    assert (tmp_path / "x" / "resources" / "zeros.bin").stat().st_size == 4 * 1024**2


def test_too_many_entries(make_fmu, monkeypatch):
    p = make_fmu(entries={f"resources/f{i}.txt": b"x" for i in range(20)})
    monkeypatch.setenv("SLUNGLOAD_MAX_ARCHIVE_ENTRIES", "10")
    with pytest.raises(errors.FmuError) as info:
        inspect_fmu(p)
    assert info.value.problems == [
        "it holds 22 entries, more than 10, the limit cosim.fmi.file.MAX_ARCHIVE_ENTRIES "
        "(raise it with SLUNGLOAD_MAX_ARCHIVE_ENTRIES)"
    ]


def test_a_lying_header_stops_the_extraction_within_the_declared_bytes(make_fmu, tmp_path):
    # the member inflates to 1 MiB but declares 1000 bytes: at most 1000 are written, then a clear error
    p = _deflated(make_fmu(), "resources/liar.bin", b"\1" * 1024**2)
    _forge_declared_size(p, "resources/liar.bin", 1000)
    info = inspect_fmu(p)  # the declared sizes are small: accepted until extraction
    with pytest.raises(errors.FmuError, match=r"archive entry 'resources/liar.bin' cannot be extracted: Bad CRC-32"):
        extract_fmu(info, tmp_path / "x")
    assert (tmp_path / "x" / "resources" / "liar.bin").stat().st_size <= 1000


def test_the_extraction_counts_what_it_writes(make_fmu, tmp_path, monkeypatch):
    # a zip reader that trusted the data instead of the header would write past the declared size:
    # the count stops it at the declared total
    p = make_fmu(entries={"resources/a.bin": b"\1" * 1000})
    info = inspect_fmu(p)
    declared = sum(zi.file_size for zi in zipfile.ZipFile(p).infolist())
    real_open = zipfile.ZipFile.open

    class Endless:
        def __init__(self, inner):
            self.inner = inner

        def read(self, n):
            return self.inner.read(n) or b"\2" * n

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.inner.close()

    monkeypatch.setattr(zipfile.ZipFile, "open", lambda self, *a, **k: Endless(real_open(self, *a, **k)))
    with pytest.raises(errors.FmuError, match=rf"inflates past the {declared} bytes the archive declares"):
        extract_fmu(info, tmp_path / "x")
    written = sum(f.stat().st_size for f in (tmp_path / "x").rglob("*") if f.is_file())
    assert written <= declared


def test_check_archive_size_raises_the_callers_error():
    zi = zipfile.ZipInfo("SystemStructure.ssd")
    zi.file_size, zi.compress_size = 2 * 1024**3 + 1, 2 * 1024**2
    with pytest.raises(errors.ScenarioError, match=r"^x\.ssp: the archive would extract too much"):
        check_archive_size([zi], "x.ssp", errors.ScenarioError)


def test_a_bad_limit_in_the_environment_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("SLUNGLOAD_MAX_ARCHIVE_BYTES", "lots")
    with pytest.raises(errors.ScenarioError, match="SLUNGLOAD_MAX_ARCHIVE_BYTES='lots': expected a positive number"):
        limit("MAX_ARCHIVE_BYTES", fmu_file.MAX_ARCHIVE_BYTES)


# -- models ------------------------------------------------------------------------------------


def _fmu(path: Path, description: str) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", description)
    return path


def _fmi2(n: int) -> str:
    rows = "".join(
        f'<ScalarVariable name="v{i}" valueReference="{i}" causality="parameter" variability="tunable">'
        '<Real start="0"/></ScalarVariable>\n'
        for i in range(n)
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" modelName="many" guid="{m}">'
        f'<CoSimulation modelIdentifier="many"/><ModelVariables>\n{rows}</ModelVariables><ModelStructure/>'
        "</fmiModelDescription>\n"
    )


def _fmi3(arrays: str) -> str:
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="3.0" modelName="arr" '
        'instantiationToken="{a}"><CoSimulation modelIdentifier="arr"/><ModelVariables>'
        '<UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="1000000000"/>'
        f"{arrays}</ModelVariables><ModelStructure/></fmiModelDescription>\n"
    )


def _array(name: str, vr: int, *dims: str) -> str:
    return (
        f'<Float64 name="{name}" valueReference="{vr}" causality="parameter" variability="tunable" start="0">'
        + "".join(f"<Dimension {d}/>" for d in dims)
        + "</Float64>"
    )


def test_a_model_past_max_variables_is_refused_while_streaming(tmp_path):
    # 200 001 variables at the default limit: refused at the 200 001st element (measured 0.4 s and
    # 40 MB for 10^6 variables through `slungload inspect`, where fmpy alone took 14 s and 3 GB)
    p = _fmu(tmp_path / "many.fmu", _fmi2(fmu_file.MAX_VARIABLES + 1))
    t = time.perf_counter()
    with pytest.raises(errors.FmuError) as info:
        inspect_fmu(p)
    assert time.perf_counter() - t < 10.0
    assert str(info.value) == (
        f"{p}: modelDescription.xml declares more than 200000 variables, the limit "
        "cosim.fmi.file.MAX_VARIABLES (raise it with SLUNGLOAD_MAX_VARIABLES)"
    )


def test_max_variables_is_raised_through_the_environment(tmp_path, monkeypatch):
    p = _fmu(tmp_path / "some.fmu", _fmi2(30))
    monkeypatch.setenv("SLUNGLOAD_MAX_VARIABLES", "20")
    with pytest.raises(errors.FmuError, match="more than 20 variables"):
        inspect_fmu(p)
    monkeypatch.setenv("SLUNGLOAD_MAX_VARIABLES", "30")
    assert len(inspect_fmu(p).description.modelVariables) == 30


def test_a_model_description_past_its_byte_limit(tmp_path, monkeypatch):
    p = _fmu(tmp_path / "wide.fmu", _fmi2(3).replace("<ModelStructure/>", "<!--" + "x" * 4000 + "--><ModelStructure/>"))
    monkeypatch.setenv("SLUNGLOAD_MAX_DESCRIPTION_BYTES", "2000")
    with pytest.raises(errors.FmuError, match="modelDescription.xml is larger than 2000 bytes.*MAX_DESCRIPTION_BYTES"):
        inspect_fmu(p)


@pytest.mark.parametrize(
    "arrays, fragment",
    [
        (
            _array("big", 2, 'start="1000000000"'),
            "variable 'big': dimensions 1000000000 make 1000000000 elements, more than 1000000, "
            "the limit cosim.fmi.file.MAX_ARRAY_ELEMENTS",
        ),
        (
            _array("square", 2, 'start="100000"', 'start="100000"'),
            "variable 'square': dimensions 100000x100000 make 10000000000 elements",
        ),
        (_array("sized", 2, 'valueReference="1"'), "variable 'sized': dimensions 1000000000 make"),
        (_array("neg", 2, 'start="-5"'), "variable 'neg': dimension size -5 is not a whole number >= 0"),
        (
            "".join(_array(f"a{i}", 2 + i, 'start="900000"') for i in range(3)),
            "the variables have 2700001 elements with their arrays expanded, more than 2000000, "
            "the limit cosim.fmi.file.MAX_ELEMENTS",
        ),
    ],
    ids=["one-dimension", "product", "structural-parameter", "negative", "per-fmu"],
)
def test_fmi3_arrays_past_the_element_limits(tmp_path, arrays, fragment):
    p = _fmu(tmp_path / "arr.fmu", _fmi3(arrays))
    with pytest.raises(errors.FmuError) as info:
        inspect_fmu(p)
    assert any(fragment in x for x in info.value.problems), info.value.problems


def test_an_array_within_the_limits_keeps_its_shape(tmp_path):
    info = inspect_fmu(_fmu(tmp_path / "ok.fmu", _fmi3(_array("q", 2, 'start="3"', 'start="4"'))))
    assert variable_shape(info.variables["q"]) == (3, 4)


# -- sweeps ------------------------------------------------------------------------------------


def _sweep_problems(text: str) -> list[str]:
    t = time.perf_counter()
    with pytest.raises(errors.ScenarioError) as info:
        parse_sweep(text, "s.yaml")
    assert time.perf_counter() - t < 10.0  # measured 0.03 s: nothing is generated
    return info.value.problems


def test_a_billion_point_grid_is_refused_before_it_is_generated():
    assert _sweep_problems(
        "name: big\nbase: default\ngrid:\n  - {key: plant.m_load, linspace: {start: 1, stop: 2, num: 1000000000}}\n"
    ) == [
        "s.yaml:3: key 'grid': the sweep would make 1000000000 cases (plant.m_load: 1000000000), more than 100000, "
        "the limit cosim.sweep.spec.MAX_SWEEP_CASES (raise it with SLUNGLOAD_MAX_SWEEP_CASES)"
    ]


def test_a_grid_product_and_a_zip_count_toward_the_cases():
    (problem,) = _sweep_problems(
        "name: big\nbase: default\ngrid:\n"
        "  - {key: plant.m_load, range: {start: 1, stop: 1000}}\n"
        "  - zip:\n"
        "      - {key: actuator.F_max, logspace: {start: 1, stop: 10, num: 1000}}\n"
        "      - {key: seed, range: {start: 1, stop: 1000}}\n"
    )
    assert "would make 1000000 cases (plant.m_load: 1000 x actuator.F_max: 1000)" in problem


def test_a_trillion_samples_are_refused_naming_the_key():
    problems = _sweep_problems(
        "name: big\nbase: default\nrandom:\n  samples: 1000000000000\n  seed: 1\n"
        "  axes:\n    - {key: plant.m_load, uniform: [1, 2]}\n"
    )
    assert problems[0].startswith("s.yaml:4: key 'random.samples': the sweep would make 1000000000000 cases")
    assert "the limit cosim.sweep.spec.MAX_SWEEP_DRAWS" in problems[1]


def test_huge_random_vectors_are_refused_by_their_draws():
    (problem,) = _sweep_problems(
        "name: big\nbase: default\nrandom:\n  samples: 10\n  seed: 1\n"
        "  axes:\n    - {key: plant.m_load, uniform: [1, 2], size: 100000000}\n"
    )
    assert problem.startswith("s.yaml:3: key 'random': the random axes would draw 1000000000 numbers")


def test_an_empty_range_is_refused():
    (problem,) = _sweep_problems("name: x\nbase: default\ngrid:\n  - {key: seed, range: {start: 5, stop: 1}}\n")
    assert problem == "s.yaml:4: key 'grid[0]': the range gives no values (stop < start)"


def test_the_case_limit_is_raised_through_the_environment(monkeypatch):
    text = "name: x\nbase: default\ngrid:\n  - {key: seed, range: {start: 1, stop: 3}}\n"
    monkeypatch.setenv("SLUNGLOAD_MAX_SWEEP_CASES", "2")
    assert "more than 2, the limit" in _sweep_problems(text)[0]
    monkeypatch.setenv("SLUNGLOAD_MAX_SWEEP_CASES", "3")
    assert len(parse_sweep(text, "s.yaml").cases()) == 3
