"""The per-user build cache: one folder per installed version and compiler, built once (two
builders at once included), a progress line per FMU built, silence when warm; the environment's
``SLUNGLOAD_BUILD_DIR`` wins."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmus import build

ROOT = Path(__file__).resolve().parents[2]
SPEC = next(s for s in build.FMUS if s.name == "actuator_omni8")  # the quickest to compile (~4 s)
_BUILDER = "import sys; from fmus import build; print(build.build_fmu(build.FMUS[int(sys.argv[1])]))"


def _cache_env(cache: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "SLUNGLOAD_BUILD_DIR"}
    env.update(XDG_CACHE_HOME=str(cache), PYTHONPATH=str(ROOT))
    return env


@pytest.fixture()
def user_cache(tmp_path, monkeypatch):
    """An empty per-user cache (``$XDG_CACHE_HOME``), no ``SLUNGLOAD_BUILD_DIR``."""
    monkeypatch.delenv("SLUNGLOAD_BUILD_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def two_cold_builders(tmp_path_factory):
    """Two processes building the same FMU at once into an empty cache: (cache, their outputs)."""
    cache = tmp_path_factory.mktemp("cache")
    cmd = [sys.executable, "-c", _BUILDER, str(build.FMUS.index(SPEC))]
    procs = [
        subprocess.Popen(
            cmd, env=_cache_env(cache), cwd=cache, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    return cache, [p.communicate(timeout=300) + (p.returncode,) for p in procs]


def test_the_default_folder_is_the_user_cache_keyed_by_version_and_compiler(user_cache, monkeypatch):
    folder = build.default_build_dir()
    assert folder.parent == user_cache / "slungload"
    assert re.fullmatch(r"\d[^-]*-[0-9a-f]{12}", folder.name) and folder.name == build.cache_key()
    monkeypatch.setattr(build, "_compiler_identity", lambda cc="gcc": "gcc (Other) 99.1\nx86_64-linux-gnu")
    assert build.default_build_dir() != folder  # another compiler, another folder
    monkeypatch.setattr(build, "_package_version", lambda: "9.9.9")
    assert build.default_build_dir().name.startswith("9.9.9-")


def test_slungload_build_dir_wins(user_cache, tmp_path, monkeypatch):
    monkeypatch.setenv("SLUNGLOAD_BUILD_DIR", str(tmp_path / "mine"))
    assert build.default_build_dir() == (tmp_path / "mine").resolve()
    assert build.fmu_path("plant") == (tmp_path / "mine" / "fmus" / "plant.fmu").resolve()


@pytest.mark.slow
def test_two_concurrent_cold_builders_build_once_one_valid_fmu(two_cold_builders):
    """Both succeed with the same path; one compiled (its progress line), the other did not."""
    cache, results = two_cold_builders
    assert [rc for _, _, rc in results] == [0, 0], [err for _, err, _ in results]
    paths = {Path(out.strip()) for out, _, _ in results}
    assert len(paths) == 1
    (fmu,) = paths
    assert fmu.parents[2] == cache / "slungload" and fmu.name == "actuator_omni8.fmu"
    said = [err for _, err, _ in results]
    built = [e for e in said if re.search(r"^building actuator_omni8\.fmu \(FMI 2\.0\) \.\.\. \d+\.\d s$", e, re.M)]
    assert len(built) == 1, said
    (other,) = [e for e in said if e not in built]  # it waited for the first, or came after it: silent
    assert other in ("waiting for another process building actuator_omni8.fmu (FMI 2.0) ...\n", ""), said
    assert zipfile.ZipFile(fmu).testzip() is None
    assert read_model_description(str(fmu)).modelName == SPEC.contract().model_name
    assert not list(fmu.parent.glob("*.part"))


@pytest.mark.slow
def test_a_warm_build_is_silent_and_compiles_nothing(two_cold_builders, monkeypatch, capfd):
    cache, results = two_cold_builders
    monkeypatch.delenv("SLUNGLOAD_BUILD_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache))

    def no_gcc(*args, **kw):
        raise AssertionError(f"compiled when warm: {args}")

    monkeypatch.setattr(build, "_run_gcc", no_gcc)
    before = Path(results[0][0].strip()).stat().st_mtime_ns
    assert str(build.build_fmu(SPEC)) == results[0][0].strip()
    assert Path(results[0][0].strip()).stat().st_mtime_ns == before
    assert capfd.readouterr() == ("", "")


def test_a_twin_library_built_cold_says_so_and_warm_is_silent(tmp_path, capfd):
    build.TWIN_LIBRARIES["test_tiny"] = ("common/linalg.c", "common/linalg.h")
    try:
        lib = build.twin_library("test_tiny", tmp_path)
        err = capfd.readouterr().err
        assert re.fullmatch(r"building test_tiny \(twin library\) \.\.\. \d+\.\d s\n", err), err
        assert build.twin_library("test_tiny", tmp_path) == lib and lib.is_file()
        assert capfd.readouterr() == ("", "")
    finally:
        del build.TWIN_LIBRARIES["test_tiny"]


def test_without_gcc_the_folder_is_named_and_a_build_says_gcc_is_missing(user_cache, monkeypatch, tmp_path):
    """No compiler on PATH: the cache folder still has a name (a run of prebuilt FMUs needs none);
    a build fails naming gcc."""
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    build._compiler_identity.cache_clear()
    try:
        assert build.default_build_dir().parent == user_cache / "slungload"
        with pytest.raises(build.BuildError, match="gcc was not found on PATH"):
            build.build_fmu(SPEC, tmp_path / "b", force=True)
    finally:
        build._compiler_identity.cache_clear()


def test_the_test_session_builds_into_its_own_folder(build_dir):
    """conftest's ``build_dir`` (``$SLUNGLOAD_TEST_BUILD_DIR``, else a temporary folder) is where this
    session's FMUs, twin libraries and native helpers go, never the user's cache."""
    from cosim.fmi import native

    keep = os.environ.get("SLUNGLOAD_TEST_BUILD_DIR")
    assert build_dir == (Path(keep).resolve() if keep else build_dir) and build_dir.is_dir()
    assert build.default_build_dir() == build_dir.resolve()
    assert native.cache_dir() == build_dir.resolve() / "native"


class _Compiled(Exception):
    """Raised by a stand-in for gcc: the build went as far as compiling."""


def test_another_compiler_rebuilds_what_the_stamps_kept(fmus, build_dir, monkeypatch):
    """Under ``$SLUNGLOAD_BUILD_DIR`` one folder serves every compiler: the stamps and the object
    keys carry the compiler's identity, so after a gcc upgrade an FMU built (and stamped) by the
    old one is compiled again, not reused (its objects included: the model files come first)."""
    monkeypatch.setattr(build, "_compiler_identity", lambda cc="gcc": "gcc (Other) 99.1\nx86_64-linux-gnu")
    compiled: list[str] = []

    def gcc(args, log_name):
        compiled.append(log_name)
        raise _Compiled(log_name)

    monkeypatch.setattr(build, "_run_gcc", gcc)
    with pytest.raises(_Compiled):
        build.build_fmu(SPEC, build_dir)
    assert compiled and "fmi2_" not in compiled[0]  # a model object, recompiled for the new compiler
    assert not list((build_dir / "obj").glob(f".{SPEC.name}-*"))  # its work folder removed


def test_two_checkouts_of_one_version_get_cache_folders_of_their_own(user_cache, monkeypatch):
    """An editable install (or a checkout on ``sys.path``) keys the per-user folder by the
    checkout's location as well, so two checkouts at one version never write over each other's
    FMUs; an installed copy (the sources inside the distribution's folder) does not."""

    class Dist:
        version = "1.2.3"

        def __init__(self, root):
            self.root = root

        def locate_file(self, path):
            return Path(self.root) / path

    monkeypatch.setattr(build.metadata, "distribution", lambda name: Dist(build.HERE.parent.parent))
    assert build._source_location() == ""  # the installed copy's own files
    installed = build.default_build_dir()
    monkeypatch.setattr(build.metadata, "distribution", lambda name: Dist("/elsewhere/site-packages"))
    assert build._source_location() == str(build.HERE.parent)  # an editable install of this checkout
    here = build.default_build_dir()
    monkeypatch.setattr(build, "HERE", Path("/other/checkout/fmus"))
    other = build.default_build_dir()
    assert len({installed, here, other}) == 3
    assert {p.name.split("-")[0] for p in (installed, here, other)} == {"1.2.3"}  # one version


def test_a_crashed_builds_litter_is_removed_under_the_lock(fmus, build_dir):
    """``.part`` files and object work folders a crashed build left are removed by the next build
    of that FMU (under its lock no one else writes them), a warm one included."""
    out = build.fmu_path(SPEC.name, build_dir)
    litter = [out.with_suffix(".fmu.999999.part"), out.with_suffix(".999999.part")]
    for path in litter:
        path.write_bytes(b"half")
    work = build_dir / "obj" / f".{SPEC.name}-crashed"
    work.mkdir(parents=True)
    (work / "x.o").write_bytes(b"half")
    stamp = out.with_suffix(".stamp")
    stamp.write_text("stale")  # the build must go under the lock
    assert build.build_fmu(SPEC, build_dir) == out
    assert not any(p.exists() for p in litter) and not work.exists()
    assert stamp.read_text() != "stale"


def test_one_install_has_one_cache_folder():
    """The engine's native helpers and our FMUs name their per-user folder by one recipe (the
    version, the compiler's identity and, for a checkout, its folder): one install, one folder
    (they were two, with the flags of each in the name)."""
    from cosim.fmi import native

    assert native._compiler_key(native._compiler() or "cc") == build.cache_key()
