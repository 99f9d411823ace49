"""The engine's own native helpers (C, compiled by the machine's gcc once per source, cached)."""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from importlib import metadata
from pathlib import Path

__all__ = ["load_helper", "cache_dir"]

_HERE = Path(__file__).resolve().parent
_LOCK = threading.Lock()
_LOADED: dict[str, ctypes.CDLL] = {}


_FLAGS = ("-std=c99", "-O2", "-shared", "-fPIC", "-Wall", "-Wextra", "-Werror")


@functools.lru_cache(maxsize=None)
def _identity(cc: str) -> str:
    """``cc --version`` and ``cc -dumpmachine``: what the compiler is, and for which target."""
    try:
        return "\n".join(
            subprocess.run([cc, arg], capture_output=True, text=True, check=False).stdout
            for arg in ("--version", "-dumpmachine")
        )
    except OSError:  # no compiler: a folder of its own, where only helpers built elsewhere could be
        return ""


def _checkout() -> str:
    """The checkout the engine runs from when it is not the installed distribution's own files (an
    editable install, or a checkout on ``sys.path``); ``""`` for an installed copy."""
    root_of_sources = _HERE.parents[2]
    try:
        root = Path(str(metadata.distribution("slungload").locate_file(""))).resolve()
    except metadata.PackageNotFoundError:
        return str(root_of_sources)
    return "" if _HERE.is_relative_to(root) else str(root_of_sources)


@functools.lru_cache(maxsize=None)
def _compiler_key(cc: str) -> str:
    """The install's cache folder name: the version and a hash of the compiler's identity and, for a
    checkout, its folder -- the recipe of the FMU build's ``cache_key`` (one folder per install;
    the flags are in each helper's file name)."""
    try:
        version = metadata.version("slungload")
    except metadata.PackageNotFoundError:
        version = "0+unknown"
    digest = hashlib.sha256()
    for part in [_identity(cc), *([_checkout()] if _checkout() else [])]:
        digest.update(part.encode())
        digest.update(b"\0")
    return f"{version}-{digest.hexdigest()[:12]}"


def cache_dir(cc: str | None = None) -> Path:
    """Where the helpers are compiled: ``$SLUNGLOAD_BUILD_DIR/native`` when it is set, else the
    per-user cache folder of this installed version and compiler ``cc``
    (``<user cache>/slungload/<version>-<key>/native``, as the FMU build's folder).

    Examples
    --------
    >>> cache_dir().name
    'native'
    """
    given = os.environ.get("SLUNGLOAD_BUILD_DIR")
    if given:
        return Path(given).resolve() / "native"
    import platformdirs

    cc = cc or _compiler() or "cc"
    return Path(platformdirs.user_cache_dir("slungload", appauthor=False)) / _compiler_key(cc) / "native"


def _compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def load_helper(name: str, without: str = "FMI 2.0 log messages are passed unformatted") -> ctypes.CDLL | None:
    """The shared library of ``cosim/fmi/native/NAME.c``, compiled on first use (keyed by the
    source's hash, written atomically), or ``None`` when no C compiler is available, the
    compile fails or the cache folder cannot be written (a ``RuntimeWarning`` then says why and,
    ``without``, what goes without the helper).

    Examples
    --------
    >>> lib = load_helper("fmi2_logger")
    >>> lib is None or hasattr(lib, "cosim_fmi2_logger")
    True
    """
    with _LOCK:
        if name in _LOADED:
            return _LOADED[name]
        src = _HERE / f"{name}.c"
        cc = _compiler()
        # the source, the flags and the compiler: a change of any builds a helper of its own
        digest = hashlib.sha256(chr(0).join([src.read_text(), *_FLAGS, _identity(cc or "cc")]).encode()).hexdigest()[
            :16
        ]
        out = cache_dir(cc) / f"{name}-{digest}.so"
        if not out.exists() and not _compile(name, src, out, cc, without):
            return None
        lib = ctypes.CDLL(str(out))
        _LOADED[name] = lib
        return lib


def _compile(name: str, src: Path, out: Path, cc: str | None, without: str) -> bool:
    """Compile ``src`` into ``out`` under a file lock (written to a temporary file, renamed whole;
    a second process waits and finds it built), saying so on stderr; False (with a warning) if not."""
    if cc is None:
        warnings.warn(f"cosim: no C compiler for the native helper {name}.c; {without}", RuntimeWarning, stacklevel=3)
        return False
    import fcntl  # POSIX, as the helpers are

    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        lock = os.open(out.with_suffix(".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:  # a read-only cache, or a file in the folder's place: the same fallback
        warnings.warn(
            f"cosim: the native helper {name}.c cannot be built: its cache folder {out.parent} is not writable"
            f" ({exc.strerror or exc}; a writable folder expected, $SLUNGLOAD_BUILD_DIR sets it); {without}",
            RuntimeWarning,
            stacklevel=3,
        )
        return False
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if out.exists():  # another process built it while this one waited
            return True
        fd, tmp = tempfile.mkstemp(prefix=f".{name}-", suffix=".so", dir=out.parent)
        os.close(fd)
        print(f"building cosim helper {name}.c ...", end="", file=sys.stderr, flush=True)
        start = time.monotonic()
        try:
            subprocess.run([cc, *_FLAGS, "-o", tmp, str(src)], check=True, capture_output=True, text=True)
            os.replace(tmp, out)
        except (OSError, subprocess.CalledProcessError) as exc:
            print(" failed", file=sys.stderr, flush=True)
            Path(tmp).unlink(missing_ok=True)
            detail = getattr(exc, "stderr", "") or exc
            warnings.warn(
                f"cosim: the native helper {name}.c did not compile ({detail}); {without}", RuntimeWarning, stacklevel=3
            )
            return False
        print(f" {time.monotonic() - start:.1f} s", file=sys.stderr, flush=True)
        return True
    finally:
        os.close(lock)
