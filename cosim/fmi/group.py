"""The master's compiled inner loop for runs of FMI 2.0 and 3.0 Co-Simulation blocks (cosim/fmi/native/fmu_group.c).

A run of consecutive FMU blocks in the master's order whose calls are plain batched Float64
``get``/``set`` and ``doStep`` (no unit conversion, no other type) is read and stepped by one
C call per phase instead of several Python and ctypes calls per block; the C calls the same
function pointers, with the same buffers, in the same order, so the numbers are the same bit
for bit. The library is one of the engine's native helpers (:mod:`cosim.fmi.native`: compiled on
first use into ``$SLUNGLOAD_BUILD_DIR/native``, or the per-user cache folder's ``native``,
keyed by the source's hash); without a C compiler, or with ``SLUNGLOAD_NATIVE_LOOP=0``, the master calls every block
from Python.

A native block (:meth:`cosim.blocks.Block.native_block`: a C ``step(ctx, t, in, out)``) joins a
run like an FMU, called in its phase; when one run is the whole system, :class:`StepRun` makes
whole macro steps (with the record rows and the taps' rows) in one C call.
"""

from __future__ import annotations

import ctypes
import functools
import os
from ctypes import POINTER, c_double, c_int, c_long, c_size_t, c_void_p
from typing import Any

import numpy as np

__all__ = ["FmuGroup", "StepRun", "library", "native_enabled"]

_LIB: Any = None
_TRIED = False


class _Slot(ctypes.Structure):
    _fields_ = [
        ("comp", c_void_p),
        ("get", c_void_p),
        ("vr_get", c_void_p),
        ("n_get", c_size_t),
        ("y_get", c_void_p),
        ("get_int", c_void_p),
        ("vr_int", c_void_p),
        ("n_int", c_size_t),
        ("buf_int", c_void_p),
        ("y_int", c_void_p),
        ("y", c_void_p),
        ("n_y", c_size_t),
        ("n_gather", c_long),
        ("dst", c_void_p),
        ("src", c_void_p),
        ("u", c_void_p),
        ("set", c_void_p),
        ("vr_set", c_void_p),
        ("n_set", c_size_t),
        ("u_set", c_void_p),
        ("step", c_void_p),
        ("h", c_double),
        ("fmi3", c_int),
        ("get_int3", c_void_p),
        ("nv_int", c_size_t),
        ("get3", c_void_p),
        ("nv_get", c_size_t),
        ("set3", c_void_p),
        ("nv_set", c_size_t),
        ("step3", c_void_p),
        ("flags", c_void_p * 3),
        ("last_t", c_void_p),
        ("nstep", c_void_p),
        ("nctx", c_void_p),
        ("nphase", c_int),
    ]


class _Group(ctypes.Structure):
    _fields_ = [
        ("slots", POINTER(_Slot)),
        ("n", c_int),
        ("sig", c_void_p),
        ("code", c_int),
        ("in_step", c_int),
        ("native_rc", c_int),
    ]


class _Tap(ctypes.Structure):
    _fields_ = [
        ("idx", c_void_p),
        ("width", c_long),
        ("buf", c_void_p),
        ("t", c_void_p),
        ("chunk", c_long),
        ("n", c_long),
    ]


class _Run(ctypes.Structure):
    _fields_ = [
        ("g", c_void_p),
        ("t0", c_double),
        ("h", c_double),
        ("k", c_long),
        ("k_end", c_long),
        ("log_every", c_long),
        ("rec_t", c_void_p),
        ("rec_v", c_void_p),
        ("n_sig", c_long),
        ("n_rec", c_long),
        ("rec_cap", c_long),
        ("check", c_int),
        ("stop_on_record", c_int),
        ("taps", POINTER(_Tap)),
        ("n_taps", c_int),
        ("phase", c_int),
        ("pos", c_int),
    ]


def native_enabled() -> bool:
    """Whether the compiled loop may be used (``SLUNGLOAD_NATIVE_LOOP`` is not ``0``).

    Examples
    --------
    >>> isinstance(native_enabled(), bool)
    True
    """
    return os.environ.get("SLUNGLOAD_NATIVE_LOOP", "1") != "0"


def library() -> Any:
    """The loaded helper library (:func:`cosim.fmi.native.load_helper`, compiled on first use); None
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
    from cosim.fmi.native import load_helper

    lib = load_helper("fmu_group", without="every FMU block is called from Python")
    if lib is not None:
        for fn in (lib.fg_read, lib.fg_read_at, lib.fg_exchange, lib.fg_advance, lib.fg_steps):
            fn.restype = c_int
        lib.fg_read.argtypes = [c_void_p, c_int, c_int]
        lib.fg_read_at.argtypes = [c_void_p, c_int, c_int, c_double]
        lib.fg_exchange.argtypes = [c_void_p, c_int, c_double, c_int]
        lib.fg_advance.argtypes = [c_void_p, c_int, c_double]
        lib.fg_steps.argtypes = [c_void_p]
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
        The master's block index and :meth:`~cosim.fmi.block.FmuBlock.native_slot` of each member,
        or, for a native block (:meth:`~cosim.blocks.Block.native_block`), ``{"native": (step,
        ctx), "phase": 1 or 2, "u": its input buffer, "y": its outputs}`` (phase 1: called by
        :attr:`read`, 2: by :attr:`exchange`).
    signals : ndarray
        The master's signal buffer (the inputs are gathered from it).
    gathers : list of ndarray
        Each member's input slots in ``signals`` (its ``u`` in :attr:`~cosim.blocks.Block.inputs` order).
    steps : list of float
        Each member's communication step.
    """

    def __init__(
        self,
        lib: Any,
        members: list[tuple[int, dict[str, Any]]],
        signals: np.ndarray,
        gathers: list[np.ndarray],
        steps: list[float],
    ) -> None:
        self._lib = lib
        self._sig = signals
        self._keep: list[Any] = []  # the index arrays the slots point into
        self.members: list[int] = []
        self._slots: list[_Slot] = []
        for (i, d), idx, h in zip(members, gathers, steps):
            src = np.ascontiguousarray(idx, dtype=np.dtype(c_long))
            dst = np.arange(len(src), dtype=np.dtype(c_long))
            self._keep += [src, dst, d]
            s = _Slot()
            if "native" in d:
                s.nstep, s.nctx = d["native"]
                s.nphase = d["phase"]
                s.y, s.n_y = d["y"].ctypes.data, d["y"].size
                s.n_gather, s.src, s.dst, s.u = len(src), src.ctypes.data, dst.ctypes.data, d["u"].ctypes.data
                self.members.append(i)
                self._slots.append(s)
                continue
            s.comp = _address(d["comp"])
            s.get, s.vr_get, s.n_get, s.y_get = (
                _address(d["get"]),
                _address(d["vr_get"]),
                d["n_get"],
                _address(d["y_get"]),
            )
            s.get_int, s.vr_int, s.n_int, s.buf_int, s.y_int = (
                _address(d["get_int"]),
                _address(d["vr_int"]),
                d["n_int"],
                _address(d["buf_int"]),
                _address(d["y_int"]),
            )
            s.y, s.n_y = d["y"].ctypes.data, d["y"].size
            s.n_gather, s.src, s.dst, s.u = len(src), src.ctypes.data, dst.ctypes.data, d["u"].ctypes.data
            s.set, s.vr_set, s.n_set, s.u_set = (
                _address(d["set"]),
                _address(d["vr_set"]),
                d["n_set"],
                _address(d["u_set"]),
            )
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
        #: ``read(start, check, t)``: read the members from ``start`` (their state outputs, then the
        #: NaN/inf check of all their outputs when ``check``; the native blocks of phase 1 are
        #: called); returns ``n``, or the position of the first that failed, with :attr:`code`.
        self.read = functools.partial(self._lib.fg_read_at, ptr)
        #: ``exchange(start, t, check)``: call the native blocks of phase 2 from ``start``;
        #: returns ``n``, or the position of the first that failed, with :attr:`code`.
        self.exchange = functools.partial(self._lib.fg_exchange, ptr)
        #: ``advance(start, t)``: gather, set and step the members from ``start``; returns ``n``,
        #: or the position of the first that failed, with :attr:`code` and :attr:`in_step`.
        self.advance = functools.partial(self._lib.fg_advance, ptr)

    @property
    def code(self) -> int:
        """The last failure's FMI status, or -1 for a non-finite output."""
        return int(self._group.code)

    @property
    def native_rc(self) -> int:
        """A native block's own nonzero return when :attr:`code` is -2."""
        return int(self._group.native_rc)

    def native_phase(self, j: int) -> int:
        """Member ``j``'s phase when it is a native block (1 read, 2 exchange), else 0."""
        return int(self._slots[j].nphase) if self._slots[j].nstep else 0

    @property
    def in_step(self) -> bool:
        """Whether the last failure of :attr:`advance` was ``doStep``'s (else ``set``'s)."""
        return bool(self._group.in_step)

    def remove(self, j: int) -> None:
        """Leave member ``j`` out from now on (an observer the master dropped)."""
        del self._slots[j]
        del self.members[j]
        self._rebuild()


class StepRun:
    """Whole macro steps of a group that is the whole system in one C call each (``fg_steps``).

    Parameters
    ----------
    group : FmuGroup
        Every block of the system, in the master's order, all at the base step.
    t0, h : float
        The base grid ``t = t0 + k*h``.
    log_every : int
        Record a row at every step ``k`` with ``k % log_every == 0`` (0: no row).
    record : object
        The record's current block: ``t`` (its time column), ``v`` (its rows, C-contiguous,
        ``v.shape[1] == signals.size``), ``rows`` (its capacity), the fill count ``n``, and
        ``roll()`` that starts a new block when it is full. The call returns when the block fills.
    check : bool
        The NaN/inf checks.
    stop_on_record : bool
        Return after each step that recorded a row (the master's listeners are then due).
    taps : list
        Objects with ``buf`` (float64, ``(chunk, len(indices))``, C-contiguous), ``t`` (float64,
        ``(chunk,)``, C-contiguous) and the fill count ``n`` (:mod:`cosim.observe.taps`, checked by the
        caller): row ``n`` takes the signals and the time at every step. A tap whose ``buf`` or
        ``t`` is another array at the next call (a flush took fresh ones) is re-read
        (:func:`cosim.observe.taps.replaced` checks the new arrays).
    indices : list of ndarray
        Each tap's slots in the signals, each in ``0 .. signals.size - 1`` (:func:`cosim.observe.taps.check`).
    """

    def __init__(
        self,
        group: FmuGroup,
        t0: float,
        h: float,
        log_every: int,
        record: Any,
        check: bool,
        stop_on_record: bool,
        taps: list[Any],
        indices: list[np.ndarray],
    ) -> None:
        self._fn = group._lib.fg_steps
        self.taps = list(taps)
        self.group, self.record = group, record
        self._block: Any = None  # the record block whose pointers the run holds
        self._keep: list[Any] = []
        self._taps = (_Tap * max(1, len(self.taps)))()
        self._first = [(tap.buf, tap.t) for tap in self.taps]
        self._held = list(self._first)  # the arrays the C holds the addresses of (kept alive)
        self._pending = False  # a call's counts not yet copied back (collect)
        for c, tap, tap_idx in zip(self._taps, self.taps, indices):
            idx = np.ascontiguousarray(tap_idx, dtype=np.dtype(c_long))
            self._keep.append(idx)
            c.idx, c.width, c.buf, c.t, c.chunk = (
                idx.ctypes.data,
                len(idx),
                tap.buf.ctypes.data,
                tap.t.ctypes.data,
                len(tap.t),
            )
        r = self.run = _Run()
        r.g = ctypes.addressof(group._group)
        r.t0, r.h, r.log_every = t0, h, log_every
        r.n_sig = record.width
        r.check, r.stop_on_record = int(check), int(stop_on_record)
        r.taps, r.n_taps = self._taps, len(self.taps)
        self._ptr = ctypes.addressof(r)

    def __call__(self, k: int, k_end: int, phase: int = 0, pos: int = 0) -> int:
        """Run steps ``k .. k_end - 1``, step ``k`` from ``phase`` (2 exchange, 3 advance; 0: the
        whole step) at member ``pos``; returns 0 (whole steps done, up to :attr:`k`; or a tap or
        the record block full) or the phase of the failure at step :attr:`k` (1 read, 2 exchange,
        3 advance) in member :attr:`pos`, or 4: tap :attr:`pos` has no free row (its flush did not
        reset its count; nothing was written past it). The record's and the taps' fill counts are updated."""
        r, taps, ctaps, rec = self.run, self.taps, self._taps, self.record
        if rec.n == rec.rows:
            rec.roll()
        if rec.v is not self._block:
            self._block = rec.v
            r.rec_t, r.rec_v, r.rec_cap = rec.t.ctypes.data, rec.v.ctypes.data, rec.rows
        n0 = r.n_rec = rec.n
        r.k, r.k_end, r.phase, r.pos = k, k_end, phase, pos
        for c, tap, held in zip(ctaps, taps, self._held):
            if tap.buf is not held[0] or tap.t is not held[1]:
                self._renew(c, tap)
            c.n = tap.n
        self._pending = True
        phase = self._fn(self._ptr)
        self.collect()
        #: Record rows the last call wrote (at most one when the listeners stop it at each row).
        self.rows_written = rec.n - n0
        return phase

    def _renew(self, c: _Tap, tap: Any) -> None:
        """Point the C at the fresh arrays a flush left in ``tap``."""
        from cosim.observe.taps import replaced

        j = self.taps.index(tap)
        replaced(j, tap, self._first[j])
        self._held[j] = (tap.buf, tap.t)
        c.buf, c.t = tap.buf.ctypes.data, tap.t.ctypes.data

    def collect(self) -> None:
        """Copy the last call's fill counts (the taps', the record's) back, once: also when an
        interrupt (a signal handler raising) landed between the call's return and the copy."""
        if self._pending:
            for c, tap in zip(self._taps, self.taps):
                tap.n = c.n
            self.record.n = self.run.n_rec
            self._pending = False

    @property
    def k(self) -> int:
        return int(self.run.k)

    @property
    def pos(self) -> int:
        return int(self.run.pos)
