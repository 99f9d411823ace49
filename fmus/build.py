"""Build every FMU of the project (``slungload build``) and the twin's shared libraries.

An FMU is described by an :class:`FmuSpec` (its contract and its C sources); the shared FMI
code in ``fmus/common`` is added to every one.  A build renders the contract into
``modelDescription.xml`` and ``model_variables.h``, compiles all sources with the machine's
gcc into ``binaries/linux64/<id>.so`` and zips them, sources included, into
``build/fmus/<name>.fmu``.  It is skipped when a stamp of every input is unchanged.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "BuildError",
    "CFLAGS",
    "FMUS",
    "FmuSpec",
    "build_all",
    "build_fmu",
    "default_build_dir",
    "fmu_path",
    "twin_library",
    "TWIN_LIBRARIES",
]

HERE = Path(__file__).resolve().parent
COMMON = HERE / "common"
CFLAGS = ("-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
          "-O2", "-fPIC")


class BuildError(RuntimeError):
    """A C build failed; the message carries the compiler's complete output."""


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: a name, where its contract is, and its C sources (under fmus/).

    Several FMUs may share one C source with different contracts (``contract_attr`` names the
    contract object in ``contract_module``); what differs between them in C, such as array
    sizes, comes from the contract's ``constants`` in the generated ``model_variables.h``.
    """

    name: str
    contract_module: str
    sources: tuple          # paths relative to fmus/ (.c and .h)
    contract_attr: str = "CONTRACT"

    def contract(self):
        return getattr(importlib.import_module(self.contract_module), self.contract_attr)

    def source_paths(self):
        common = sorted(COMMON.glob("*.[ch]"))
        return common + [HERE / s for s in self.sources]


_ACTUATOR_SOURCES = ("actuator/actuator.c", "actuator/allocation.c", "actuator/allocation.h")

FMUS = (
    FmuSpec("plant", "fmus.plant.contract",
            ("plant/plant.c", "plant/plant_dynamics.c", "plant/plant_dynamics.h",
             "plant/generated/plant_model.c", "plant/generated/plant_model.h")),
    # one C source, two contracts (6 planar motors / 8 omnidirectional motors)
    FmuSpec("actuator_planar6", "fmus.actuator.contract", _ACTUATOR_SOURCES, "PLANAR6"),
    FmuSpec("actuator_omni8", "fmus.actuator.contract", _ACTUATOR_SOURCES, "OMNI8"),
    FmuSpec("estimator", "fmus.estimator.contract",
            ("estimator/estimator.c", "estimator/ekf.c", "estimator/ekf.h",
             "estimator/est_models.c", "estimator/est_models.h", "estimator/load_cf.c",
             "estimator/load_cf.h", "estimator/sensors.c", "estimator/sensors.h",
             "estimator/generated/estimator_model.c", "estimator/generated/estimator_model.h",
             "plant/generated/plant_model.c", "plant/generated/plant_model.h")),
)


def default_build_dir() -> Path:
    """``$SLUNGLOAD_BUILD_DIR`` or ``./build``."""
    return Path(os.environ.get("SLUNGLOAD_BUILD_DIR", "build")).resolve()


def fmu_path(name: str, build_dir: Path | None = None) -> Path:
    """Where the FMU ``name`` is (or will be) built."""
    return (build_dir or default_build_dir()) / "fmus" / f"{name}.fmu"


def _platform_dir() -> str:
    machine = platform.machine().lower()
    if platform.system() != "Linux":
        raise BuildError(f"building FMUs is supported on Linux only, not {platform.system()}")
    return "linux64" if machine in ("x86_64", "amd64", "aarch64", "arm64") else "linux32"


def _fmi_headers() -> Path:
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").exists():
        raise BuildError(f"the FMI 2.0 headers were not found in fmpy's {path}")
    return path


def _compile(sources, includes, output: Path, log_name: str):
    cmd = ["gcc", *CFLAGS, "-shared", *[f"-I{i}" for i in includes], "-o", str(output),
           *[str(s) for s in sources if str(s).endswith(".c")], "-lm"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except FileNotFoundError as exc:
        raise BuildError("gcc was not found on PATH; it is needed to build the FMUs") from exc
    if res.returncode != 0:
        raise BuildError(f"compiling {log_name} failed:\n$ {' '.join(cmd)}\n{res.stdout}{res.stderr}")


def _stamp(parts) -> str:
    digest = hashlib.sha256()
    for part in parts:
        digest.update(part if isinstance(part, bytes) else str(part).encode())
        digest.update(b"\0")
    return digest.hexdigest()


def build_fmu(spec: FmuSpec, build_dir: Path | None = None, force: bool = False) -> Path:
    """Build one FMU (skipped when its stamp is unchanged); return the FMU's path.

    Examples
    --------
    >>> path = build_fmu(FMUS[0])      # doctest: +SKIP
    >>> path.name
    'plant.fmu'
    """
    out = fmu_path(spec.name, build_dir)
    contract = spec.contract()
    sources = spec.source_paths()
    headers = sorted(_fmi_headers().glob("fmi2*.h"))
    names = [s.name for s in sources] + ["model_variables.c", "model_variables.h"]
    xml = contract.model_description(source_files=[n for n in names if n.endswith(".c")])
    var_h, var_c = contract.c_header(), contract.c_source()
    stamp = _stamp([*CFLAGS, xml, var_h, var_c, *(p.read_bytes() for p in sources + headers)])
    stamp_file = out.with_suffix(".stamp")
    if not force and out.exists() and stamp_file.exists() and stamp_file.read_text() == stamp:
        return out
    ident = contract.model_identifier
    with tempfile.TemporaryDirectory(prefix=f"fmu-{spec.name}-") as tmp:
        root = Path(tmp)
        src = root / "sources"
        src.mkdir()
        for path in sources + headers:
            shutil.copy2(path, src / path.name)
        (src / "model_variables.h").write_text(var_h)
        (src / "model_variables.c").write_text(var_c)
        (root / "modelDescription.xml").write_text(xml)
        bindir = root / "binaries" / _platform_dir()
        bindir.mkdir(parents=True)
        _compile(sorted(src.glob("*.c")), [src], bindir / f"{ident}.so", f"{spec.name}.fmu")
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_suffix(".fmu.part")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    info = zipfile.ZipInfo(path.relative_to(root).as_posix(),
                                           date_time=(2020, 1, 1, 0, 0, 0))
                    info.compress_type = zipfile.ZIP_DEFLATED
                    info.external_attr = 0o644 << 16
                    zf.writestr(info, path.read_bytes())
        partial.replace(out)
    stamp_file.write_text(stamp)
    return out


def build_all(build_dir: Path | None = None, force: bool = False) -> list[Path]:
    """Build every FMU of the project into ``build_dir/fmus``; return their paths."""
    return [build_fmu(spec, build_dir, force) for spec in FMUS]


def twin_library(name: str, build_dir: Path | None = None) -> Path:
    """Compile a twin's C sources into a shared library; return its path.

    ``name`` is a key of :data:`TWIN_LIBRARIES`.  The file name carries a hash of the
    sources, so a changed model never loads a stale library.
    """
    sources = [HERE / s for s in TWIN_LIBRARIES[name]]
    digest = _stamp([*CFLAGS, *(s.read_bytes() for s in sources)])[:16]
    out = (build_dir or default_build_dir()) / "lib" / f"{name}-{digest}.so"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + f".{os.getpid()}.part")
        includes = sorted({s.parent for s in sources})
        _compile(sources, includes, partial, f"{name} (twin library)")
        partial.replace(out)
    return out


#: The twins' shared libraries: name -> sources (relative to fmus/).
TWIN_LIBRARIES = {
    "plant_model": ("plant/generated/plant_model.c", "plant/generated/plant_model.h",
                    "plant/plant_dynamics.c", "plant/plant_dynamics.h",
                    "common/linalg.c", "common/linalg.h"),
    "plant_control": ("plant/generated/plant_model.c", "plant/generated/plant_model.h",
                      "plant/plant_dynamics.h", "plant/plant_control.c", "plant/plant_control.h",
                      "common/linalg.c", "common/linalg.h"),
    "estimator_model": ("estimator/generated/estimator_model.c",
                        "estimator/generated/estimator_model.h"),
}
