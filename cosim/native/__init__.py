"""The engine's own native helpers (C, compiled by the machine's gcc once per source, cached)."""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
import warnings
from pathlib import Path

__all__ = ["load_helper"]

_HERE = Path(__file__).resolve().parent
_LOCK = threading.Lock()
_LOADED: dict[str, ctypes.CDLL] = {}


def _cache_dir() -> Path:
    """``$SLUNGLOAD_BUILD_DIR/native`` (the build folder's convention: ``./build`` by default)."""
    return Path(os.environ.get("SLUNGLOAD_BUILD_DIR", "build")).resolve() / "native"


def load_helper(name: str) -> ctypes.CDLL | None:
    """The shared library of ``cosim/native/NAME.c``, compiled on first use (keyed by the
    source's hash, written atomically), or ``None`` when no C compiler is available.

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
        digest = hashlib.sha256(src.read_bytes()).hexdigest()[:16]
        out = _cache_dir() / f"{name}-{digest}.so"
        if not out.exists():
            cc = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
            if cc is None:
                warnings.warn(f"cosim: no C compiler for the native helper {name}.c; FMI 2.0 log "
                              "messages are passed unformatted", RuntimeWarning, stacklevel=2)
                return None
            out.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{name}-", suffix=".so", dir=out.parent)
            os.close(fd)
            try:
                subprocess.run([cc, "-std=c99", "-O2", "-shared", "-fPIC", "-Wall", "-Wextra", "-Werror",
                                "-o", tmp, str(src)], check=True, capture_output=True, text=True)
                os.replace(tmp, out)
            except (OSError, subprocess.CalledProcessError) as exc:
                Path(tmp).unlink(missing_ok=True)
                detail = getattr(exc, "stderr", "") or exc
                warnings.warn(f"cosim: the native helper {name}.c did not compile ({detail}); FMI 2.0 "
                              "log messages are passed unformatted", RuntimeWarning, stacklevel=2)
                return None
        lib = ctypes.CDLL(str(out))
        _LOADED[name] = lib
        return lib
