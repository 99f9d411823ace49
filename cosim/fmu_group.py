"""The master's compiled inner loop for runs of FMI 2.0 and 3.0 Co-Simulation blocks (cosim/native/fmu_group.c).

A run of consecutive FMU blocks in the master's order whose calls are plain batched Float64
``get``/``set`` and ``doStep`` (no unit conversion, no other type) is read and stepped by one
C call per phase instead of several Python and ctypes calls per block; the C calls the same
function pointers, with the same buffers, in the same order, so the numbers are the same bit
for bit. The library is one of the engine's native helpers (:mod:`cosim.native`: compiled on
first use into ``$SLUNGLOAD_BUILD_DIR/native``, or the per-user cache folder's ``native``,
keyed by the source's hash); without a C compiler, or with ``SLUNGLOAD_NATIVE_LOOP=0``, the master calls every block
from Python.
"""

from __future__ import annotations

import ctypes
import functools
import os
from ctypes import POINTER, c_double, c_int, c_long, c_size_t, c_void_p
from typing import Any

import numpy as np

__all__ = ["FmuGroup", "library", "native_enabled"]

_LIB: Any = None
_TRIED = False


class _Slot(ctypes.Structure):
    _fields_ = [
        ("comp", c_void_p), ("get", c_void_p), ("vr_get", c_void_p), ("n_get", c_size_t), ("y_get", c_void_p),
        ("get_int", c_void_p), ("vr_int", c_void_p), ("n_int", c_size_t), ("buf_int", c_void_p), ("y_int", c_void_p),
        ("y", c_void_p), ("n_y", c_size_t),
        ("n_gather", c_long), ("dst", c_void_p), ("src", c_void_p), ("u", c_void_p),
        ("set", c_void_p), ("vr_set", c_void_p), ("n_set", c_size_t), ("u_set", c_void_p),
        ("step", c_void_p), ("h", c_double),
        ("fmi3", c_int), ("get_int3", c_void_p), ("nv_int", c_size_t), ("get3", c_void_p), ("nv_get", c_size_t),
        ("set3", c_void_p), ("nv_set", c_size_t),
        ("step3", c_void_p), ("flags", c_void_p * 3), ("last_t", c_void_p),
    ]


class _Group(ctypes.Structure):
    _fields_ = [("slots", POINTER(_Slot)), ("n", c_int), ("sig", c_void_p), ("code", c_int), ("in_step", c_int)]


def native_enabled() -> bool:
    """Whether the compiled loop may be used (``SLUNGLOAD_NATIVE_LOOP`` is not ``0``).

    Examples
    --------
    >>> isinstance(native_enabled(), bool)
    True
    """
    return os.environ.get("SLUNGLOAD_NATIVE_LOOP", "1") != "0"


def library() -> Any:
    """The loaded helper library (:func:`cosim.native.load_helper`, compiled on first use); None
    when it cannot be built (a ``RuntimeWarning`` then says why, once per process).

    Examples
    --------
    >>> lib = library()
    >>> lib is None or hasattr(lib, "fg_advance")
    True
    """
    global _LIB, _TRIED
    if _TRIED:
        return _LIB
    _TRIED = True
    from .native import load_helper

    lib = load_helper("fmu_group", without="every FMU block is called from Python")
    if lib is not None:
        for fn in (lib.fg_read, lib.fg_advance):
            fn.restype = c_int
        lib.fg_read.argtypes = [c_void_p, c_int, c_int]
        lib.fg_advance.argtypes = [c_void_p, c_int, c_double]
    _LIB = lib
    return lib


def _address(x: Any) -> int | None:
    """The address behind ``x``: a ctypes pointer, array or function, an ndarray, a ctypes
    ``double`` or ``bool`` (its own), an int; None for None."""
    if x is None or isinstance(x, int):
        return x
    if isinstance(x, np.ndarray):
        return x.ctypes.data
    if isinstance(x, (c_double, ctypes.c_bool)):  # a value the C writes: its own address
        return ctypes.addressof(x)
    return ctypes.cast(x, c_void_p).value


class FmuGroup:
    """Consecutive blocks read and stepped by one C call per phase.

    Parameters
    ----------
    lib : ctypes library
        :func:`library`.
    members : list of (index, slot dict)
        The master's block index and :meth:`~cosim.fmu_block.FmuBlock.native_slot` of each member.
    signals : ndarray
        The master's signal buffer (the inputs are gathered from it).
    gathers : list of ndarray
        Each member's input slots in ``signals`` (its ``u`` in :attr:`~cosim.blocks.Block.inputs` order).
    steps : list of float
        Each member's communication step.
    """

    def __init__(self, lib: Any, members: list[tuple[int, dict[str, Any]]], signals: np.ndarray,
                 gathers: list[np.ndarray], steps: list[float]) -> None:
        self._lib = lib
        self._sig = signals
        self._keep: list[Any] = []   # the index arrays the slots point into
        self.members: list[int] = []
        self._slots: list[_Slot] = []
        for (i, d), idx, h in zip(members, gathers, steps):
            src = np.ascontiguousarray(idx, dtype=np.dtype(c_long))
            dst = np.arange(len(src), dtype=np.dtype(c_long))
            self._keep += [src, dst, d]
            s = _Slot()
            s.comp = _address(d["comp"])
            s.get, s.vr_get, s.n_get, s.y_get = (_address(d["get"]), _address(d["vr_get"]), d["n_get"],
                                                 _address(d["y_get"]))
            s.get_int, s.vr_int, s.n_int, s.buf_int, s.y_int = (
                _address(d["get_int"]), _address(d["vr_int"]), d["n_int"], _address(d["buf_int"]),
                _address(d["y_int"]))
            s.y, s.n_y = d["y"].ctypes.data, d["y"].size
            s.n_gather, s.src, s.dst, s.u = len(src), src.ctypes.data, dst.ctypes.data, d["u"].ctypes.data
            s.set, s.vr_set, s.n_set, s.u_set = (_address(d["set"]), _address(d["vr_set"]), d["n_set"],
                                                 _address(d["u_set"]))
            s.h = h
            if d.get("fmi3"):  # the same calls through FMI 3.0's signatures
                s.fmi3 = 1
                s.get3, s.nv_get, s.set3, s.nv_set = s.get, d["nv_get"], s.set, d["nv_set"]
                s.get_int3, s.nv_int = s.get_int, d["nv_int"]
                s.get = s.set = s.get_int = None
                s.step3 = _address(d["step"])
                s.flags[:] = [_address(f) for f in d["flags"]]
                s.last_t = _address(d["last_t"])
            else:
                s.step = _address(d["step"])
            self.members.append(i)
            self._slots.append(s)
        self._group = _Group()
        self._group.sig = signals.ctypes.data
        self._rebuild()

    def _rebuild(self) -> None:
        self.n = len(self._slots)
        self._array = (_Slot * self.n)(*self._slots)
        g = self._group
        g.slots, g.n = self._array, self.n
        ptr = ctypes.addressof(g)
        #: ``read(start, check)``: read the members from ``start`` (their state outputs, then the
        #: NaN/inf check of all their outputs when ``check``); returns ``n``, or the position of
        #: the first that failed, with :attr:`code`.
        self.read = functools.partial(self._lib.fg_read, ptr)
        #: ``advance(start, t)``: gather, set and step the members from ``start``; returns ``n``,
        #: or the position of the first that failed, with :attr:`code` and :attr:`in_step`.
        self.advance = functools.partial(self._lib.fg_advance, ptr)

    @property
    def code(self) -> int:
        """The last failure's FMI status, or -1 for a non-finite output."""
        return int(self._group.code)

    @property
    def in_step(self) -> bool:
        """Whether the last failure of :attr:`advance` was ``doStep``'s (else ``set``'s)."""
        return bool(self._group.in_step)

    def remove(self, j: int) -> None:
        """Leave member ``j`` out from now on (an observer the master dropped)."""
        del self._slots[j]
        del self.members[j]
        self._rebuild()
