"""ctypes binding of allocation.c, for tests and benchmarks only.

The FMU does not use this module: it links allocation.c directly.  ``build``
compiles allocation.c (plus optional extra C sources, e.g. the benchmark
driver) with the project's strict flags into a shared library in a caller
supplied directory and returns an :class:`AllocLib`.
"""

from __future__ import annotations

import ctypes as ct
import os
import subprocess
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "allocation.c"
CFLAGS = ["-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-fPIC"]

MAX_WRENCH = 6
MAX_MOTOR = 16
MODE_WEIGHTED = 0
MODE_DIRECTION = 1
OK, ERR_ARG, ERR_INPUT, ERR_MAXITER, ERR_NUMERIC = 0, -1, -2, -3, -4
SAT_TOL = 1e-9
STATE_UNKNOWN = 2


class AllocConfig(ct.Structure):
    _fields_ = [
        ("n_wrench", ct.c_int),
        ("n_motor", ct.c_int),
        ("A", ct.c_double * (MAX_WRENCH * MAX_MOTOR)),
        ("F_max", ct.c_double),
        ("weight", ct.c_double * MAX_WRENCH),
        ("mode", ct.c_int),
        ("held_mask", ct.c_uint),
    ]

    @property
    def matrix(self) -> np.ndarray:
        m, n = self.n_wrench, self.n_motor
        return np.array(self.A[: m * n], dtype=float).reshape(m, n)

    @matrix.setter
    def matrix(self, A) -> None:
        A = np.asarray(A, dtype=float)
        self.n_wrench, self.n_motor = A.shape
        flat = A.ravel()
        for i in range(MAX_WRENCH * MAX_MOTOR):
            self.A[i] = flat[i] if i < flat.size else 0.0

    @property
    def weights(self) -> np.ndarray:
        return np.array(self.weight[: self.n_wrench], dtype=float)


class AllocInfo(ct.Structure):
    _fields_ = [
        ("iter_stage1", ct.c_int),
        ("iter_stage2", ct.c_int),
        ("scale", ct.c_double),
        ("obj_stage1", ct.c_double),
        ("n_working", ct.c_int),
        ("rank", ct.c_int),
    ]


_dp = ct.POINTER(ct.c_double)
_ip = ct.POINTER(ct.c_int)


def build(outdir: os.PathLike, extra_sources=(), name="liballoc.so", extra_flags=()) -> "AllocLib":
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    lib = outdir / name
    cmd = [
        "gcc",
        *CFLAGS,
        *extra_flags,
        "-shared",
        "-I",
        str(HERE),
        str(SOURCE),
        *map(str, extra_sources),
        "-o",
        str(lib),
        "-lm",
    ]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return AllocLib(lib)


class AllocLib:
    def __init__(self, path):
        self.path = Path(path)
        L = self.lib = ct.CDLL(str(path))
        cfgp = ct.POINTER(AllocConfig)
        L.alloc_config_planar6.argtypes = [cfgp, ct.c_double]
        L.alloc_config_planar6.restype = None
        L.alloc_config_omni8.argtypes = [cfgp, ct.c_double]
        L.alloc_config_omni8.restype = None
        L.alloc_config_check.argtypes = [cfgp]
        L.alloc_config_check.restype = ct.c_int
        L.alloc_solve.argtypes = [cfgp, _dp, _ip, _dp, _dp, _ip]
        L.alloc_solve.restype = ct.c_int
        L.alloc_solve_ex.argtypes = [cfgp, _dp, _ip, _dp, _dp, _ip, ct.POINTER(AllocInfo)]
        L.alloc_solve_ex.restype = ct.c_int
        L.alloc_solve_warm.argtypes = [cfgp, _dp, _ip, _ip, _dp, _dp, _ip, _ip]
        L.alloc_solve_warm.restype = ct.c_int
        L.motor_omega_peak.argtypes = [_dp, ct.c_double, ct.c_double, _ip]
        L.motor_omega_peak.restype = ct.c_double
        L.alloc_span_ok.argtypes = [cfgp, _ip]
        L.alloc_span_ok.restype = ct.c_int
        L.motor_poly_peak.argtypes = [_dp]
        L.motor_poly_peak.restype = ct.c_double
        L.motor_omega.argtypes = [_dp, ct.c_double, _ip]
        L.motor_omega.restype = ct.c_double

    # configuration helpers --------------------------------------------
    def planar6(self, F_max=20.0, mode=MODE_WEIGHTED) -> AllocConfig:
        cfg = AllocConfig()
        self.lib.alloc_config_planar6(ct.byref(cfg), F_max)
        cfg.mode = mode
        return cfg

    def omni8(self, F_max=20.0, mode=MODE_WEIGHTED) -> AllocConfig:
        cfg = AllocConfig()
        self.lib.alloc_config_omni8(ct.byref(cfg), F_max)
        cfg.mode = mode
        return cfg

    def check(self, cfg) -> int:
        return self.lib.alloc_config_check(ct.byref(cfg))

    # solver -----------------------------------------------------------
    def solve(self, cfg, u, ok=None):
        """Returns (rc, F, u_real, saturated, info-dict)."""
        m, n = cfg.n_wrench, cfg.n_motor
        u = np.ascontiguousarray(u, dtype=float)
        F = np.full(n, np.nan)
        ur = np.full(m, np.nan)
        sat = ct.c_int(-7)
        info = AllocInfo()
        okp = None
        if ok is not None:
            oka = (ct.c_int * n)(*[int(v) for v in ok])
            okp = ct.cast(oka, _ip)
        rc = self.lib.alloc_solve_ex(
            ct.byref(cfg),
            u.ctypes.data_as(_dp),
            okp,
            F.ctypes.data_as(_dp),
            ur.ctypes.data_as(_dp),
            ct.byref(sat),
            ct.byref(info),
        )
        d = {f: getattr(info, f) for f, _ in AllocInfo._fields_}
        return rc, F, ur, sat.value, d

    def solve_warm(self, cfg, u, state, ok=None):
        """Warm-started solve; ``state`` (int32 array, one per motor) is updated in place.

        Returns (rc, F, u_real, saturated, warm)."""
        m, n = cfg.n_wrench, cfg.n_motor
        u = np.ascontiguousarray(u, dtype=float)
        if state.dtype != np.int32 or state.shape != (n,) or not state.flags.c_contiguous:
            raise ValueError(f"state must be a contiguous int32 array of {n} motors")
        F = np.full(n, np.nan)
        ur = np.full(m, np.nan)
        sat, warm = ct.c_int(-7), ct.c_int(-7)
        okp = None
        if ok is not None:
            oka = (ct.c_int * n)(*[int(v) for v in ok])
            okp = ct.cast(oka, _ip)
        rc = self.lib.alloc_solve_warm(
            ct.byref(cfg),
            u.ctypes.data_as(_dp),
            okp,
            state.ctypes.data_as(_ip),
            F.ctypes.data_as(_dp),
            ur.ctypes.data_as(_dp),
            ct.byref(sat),
            ct.byref(warm),
        )
        return rc, F, ur, sat.value, warm.value

    def span_ok(self, cfg, ok=None) -> int:
        okp = None
        if ok is not None:
            oka = (ct.c_int * cfg.n_motor)(*[int(v) for v in ok])
            okp = ct.cast(oka, _ip)
        return self.lib.alloc_span_ok(ct.byref(cfg), okp)

    # motor polynomial ---------------------------------------------------
    def poly_peak(self, poly) -> float:
        p = (ct.c_double * 5)(*poly)
        return self.lib.motor_poly_peak(p)

    def omega(self, poly, F):
        p = (ct.c_double * 5)(*poly)
        cl = ct.c_int(-7)
        w = self.lib.motor_omega(p, float(F), ct.byref(cl))
        return w, cl.value

    def omega_peak(self, poly, F_peak, F):
        """motor_omega_peak: eq 9 with the peak precomputed; returns (omega, clamped)."""
        p = (ct.c_double * 5)(*poly)
        cl = ct.c_int(-7)
        w = self.lib.motor_omega_peak(p, float(F_peak), float(F), ct.byref(cl))
        return w, cl.value
