"""The seam between the FMU block and the FMI C API: the adapter contract, variable types, the FMU log.

:class:`~cosim.fmi.block.FmuBlock` is one block API over several FMI versions and interfaces, as
FMPy keeps ``fmi2.py`` and ``fmi3.py`` apart behind one ``simulate_fmu``. The block owns what is
the same for all of them: ports (names, mappings, units, feedthrough), the buffers the master
binds, the order of the batched calls. An *adapter* owns one FMU instance through one FMI version
and interface: loading the binary, the calling sequence of the standard, and the typed C calls.

Adapters today: :class:`cosim.fmi.fmi2_cs.Fmi2CsAdapter`, :class:`cosim.fmi.fmi3_cs.Fmi3CsAdapter`, and
for Model Exchange :class:`cosim.fmi.me.Fmi2MeAdapter` and :class:`cosim.fmi.me.Fmi3MeAdapter`.
The block picks one from ``ADAPTERS`` in :mod:`cosim.fmi.block` by ``(fmiVersion, interface)``;
a new one (Model Exchange: an ME instance integrated by a solver between communication points)
subclasses :class:`FmuAdapter`, implements the methods below and adds its row there.

Contract (every method raises :class:`~cosim.errors.FmuError` during set-up and
:class:`~cosim.errors.StepError` during the run, with the FMU's recent log appended):

- ``__init__(info, name, unzip_dir)``: nothing loaded yet.
- :meth:`FmuAdapter.instantiate`: load the binary (:meth:`FmuAdapter.load` wraps fmpy's slave
  classes: a clear FmuError, the working directory restored) and create the instance
  (``validate`` stops here and calls :meth:`FmuAdapter.close`).
- :meth:`FmuAdapter.initialize` ``(t0, before_init)``: set up and initialize; ``before_init()``
  is called once in the state where parameters and start values may be set (it calls
  :meth:`FmuAdapter.set_values`). On return, :meth:`FmuAdapter.do_step` from ``t0`` is legal.
- :meth:`FmuAdapter.float64_call` ``(get, vrs, n_values, ptr)``: the batched Float64 (FMI 2.0
  Real) fast path as ``(c_function, args)``; the block calls ``c_function(*args)`` each step and
  passes a status above ``Warning`` to :meth:`FmuAdapter.check`.
- :meth:`FmuAdapter.typed_call` ``(get, type, vrs, buffer)``: the same for any other type
  (``buffer`` a numpy array of ``TYPES[type].dtype``).
- :meth:`FmuAdapter.set_values` / :meth:`FmuAdapter.get_values`: slow typed calls by lists.
- :meth:`FmuAdapter.do_step` ``(t, h)``: advance ``t -> t + h``; raise
  :class:`~cosim.errors.TerminationRequested` when the FMU asks to end the simulation (then only
  getters and :meth:`FmuAdapter.close` follow), :class:`~cosim.errors.StepError` on a failure.
- :meth:`FmuAdapter.close`: terminate (when initialized) and free; never raises.
- :meth:`FmuAdapter.get_state` / :meth:`FmuAdapter.set_state` / :meth:`FmuAdapter.free_state`: the
  FMU state (``fmi2GetFMUstate`` ..., FMI 3.0 ``fmi3GetFMUState`` ...) for the coupling scheme
  ``iterate`` (:mod:`cosim.coupling`), which rolls a macro step back; an adapter names its three C
  functions in :attr:`FmuAdapter.state_calls` (None: it cannot).
- :meth:`FmuAdapter.reset`: terminate (when initialized) and reset the instance to its state just
  after instantiation (``fmi2Reset``, ``fmi3Reset``), so a new run can reuse it
  (:mod:`cosim.fmi.reuse`); an adapter names the C function in :attr:`FmuAdapter.reset_call`
  (None: it cannot, and each run gets a fresh instance).
"""

from __future__ import annotations

import collections
import os
from collections.abc import Callable, Sequence
from ctypes import byref, c_int, c_void_p
from ctypes import c_uint as _c_uint
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim import errors
from cosim.fmi.file import FmuInfo

__all__ = ["FmuAdapter", "VarType", "TYPES", "STATUS_LABELS", "clear_log", "log_message", "recent_log"]

#: Labels of the FMI status codes (the same numbers in FMI 2.0 and 3.0).
STATUS_LABELS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_LOG: dict[str, collections.deque[str]] = {}


@dataclass(frozen=True)
class VarType:
    """How a numeric FMI type travels: its C buffer type, its C function suffix, integer or not.

    Every port carries a float64 in the master's buffers; an integer type (Boolean and
    Enumeration included) is rounded half to even on the way in and exact on the way out up to
    2**53.
    """

    dtype: Any
    suffix: str
    integer: bool


#: Numeric FMI types carried as ports (FMI 2.0 and 3.0 names). String, Binary and Clock are not.
TYPES: dict[str, VarType] = {
    "Real": VarType(np.float64, "Real", False),
    "Integer": VarType(np.intc, "Integer", True),
    "Enumeration": VarType(np.intc, "Integer", True),  # FMI 2.0 (FMI 3.0's is overridden by the adapter)
    "Boolean": VarType(np.intc, "Boolean", True),  # FMI 2.0's fmi2Boolean is an int
    "Float64": VarType(np.float64, "Float64", False),
    "Float32": VarType(np.float32, "Float32", False),
    "Int8": VarType(np.int8, "Int8", True),
    "UInt8": VarType(np.uint8, "UInt8", True),
    "Int16": VarType(np.int16, "Int16", True),
    "UInt16": VarType(np.uint16, "UInt16", True),
    "Int32": VarType(np.int32, "Int32", True),
    "UInt32": VarType(np.uint32, "UInt32", True),
    "Int64": VarType(np.int64, "Int64", True),
    "UInt64": VarType(np.uint64, "UInt64", True),
}


def log_message(name: bytes | str | None, status: int, category: bytes | None, message: bytes | None) -> None:
    """File one FMU log message under its instance name (the last 20 are kept per instance)."""
    key = name.decode("utf-8", "replace") if isinstance(name, bytes) else (name or "")
    label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
    text = (message or b"").decode("utf-8", "replace")
    _LOG.setdefault(key, collections.deque(maxlen=20)).append(f"[{label}] {text}")


def recent_log(name: str) -> str:
    """The last five messages of instance ``name``, as a suffix for an error message."""
    msgs = list(_LOG.get(name, ()))
    return ("; FMU log: " + " | ".join(msgs[-5:])) if msgs else ""


def clear_log(name: str) -> None:
    """Forget the messages of instance ``name`` (a new instance starts with an empty log)."""
    _LOG[name] = collections.deque(maxlen=20)


class FmuAdapter:
    """One FMU instance through one FMI version and interface (see the module docstring).

    Parameters
    ----------
    info : FmuInfo
        The FMU, as :func:`~cosim.fmi.file.inspect_fmu` read it.
    name : str
        Instance (and block) name; messages and errors carry it.
    unzip_dir : str
        Folder the FMU was extracted into.
    """

    #: Type table of this FMI version (a subclass may override entries, e.g. FMI 3.0 Boolean).
    types: dict[str, VarType] = TYPES
    #: The C functions that get, set and free an FMU state, or None when the adapter cannot.
    state_calls: tuple[str, str, str] | None = None
    #: The C function that resets an instance to as instantiated (``fmi2Reset``), or None when the adapter cannot.
    reset_call: str | None = None

    def __init__(self, info: FmuInfo, name: str, unzip_dir: str) -> None:
        self.info = info
        self.name = name
        self.unzip_dir = unzip_dir
        self.fmu: Any = None
        self.comp: Any = None
        self.initialized = False

    # -- to implement -------------------------------------------------------------------------
    def instantiate(self) -> None:
        """Load the binary and create the instance."""
        raise NotImplementedError

    def initialize(self, t0: float, before_init: Callable[[], None]) -> None:
        """Initialize at ``t0``; ``before_init()`` sets parameters and start values."""
        raise NotImplementedError

    def float64_call(self, get: bool, vrs: Any, n_vrs: int, n_values: int, ptr: Any) -> tuple[Any, tuple]:
        """``(c_function, args)`` of one batched Float64 get or set."""
        raise NotImplementedError

    def typed_call(self, get: bool, typ: str, vrs: Any, n_vrs: int, buffer: np.ndarray) -> tuple[Any, tuple]:
        """``(c_function, args)`` of one batched get or set of type ``typ`` into/from ``buffer``."""
        raise NotImplementedError

    def do_step(self, t: float, h: float) -> None:
        """Advance ``t -> t + h``."""
        raise NotImplementedError

    # -- shared -------------------------------------------------------------------------------
    def terminate_and_free(self) -> None:
        """``terminate`` (when initialized) and ``freeInstance``, in the standard's order.

        fmpy names both calls alike in FMI 2.0 and 3.0, CS and ME, so one body serves every adapter.
        """
        fmu = self.fmu
        try:
            if self.initialized:
                fmu.terminate()
        finally:
            fmu.freeInstance()  # fmpy's freeInstance unloads the library too

    def load(self, slave_class: Any) -> Any:
        """Create fmpy's ``slave_class`` for this FMU (loads the binary), or raise FmuError.

        fmpy changes into the binary's folder to load it and stays there when the load fails;
        the working directory is restored here whatever happens.
        """
        md = self.info.description
        cwd = os.getcwd()
        try:
            return slave_class(
                guid=md.guid,
                unzipDirectory=self.unzip_dir,
                modelIdentifier=self._model_identifier(),
                instanceName=self.name,
            )
        except Exception as exc:  # fmpy raises OSError / plain Exception for a binary that will not load
            raise errors.FmuError(f"{self.info.path}: block '{self.name}': the binary does not load: {exc}") from exc
        finally:
            os.chdir(cwd)

    def _model_identifier(self) -> str:
        return self.info.description.coSimulation.modelIdentifier

    def default_tolerance(self) -> float | None:
        """The FMU's ``DefaultExperiment`` ``tolerance``, given to ``fmi2SetupExperiment`` /
        ``fmi3EnterInitializationMode`` as fmpy's ``simulate_fmu`` does (an FMU with an internal
        variable-step solver integrates to it); None when the FMU states none."""
        de = self.info.description.defaultExperiment
        if de is None or de.tolerance in (None, ""):
            return None
        return float(de.tolerance)

    def set_values(self, typ: str, vrs: Sequence[int], values: Sequence[float]) -> None:
        """Set variables of type ``typ`` (values as floats; integers rounded half to even)."""
        vt = self.types[typ]
        x = np.asarray(values, dtype=np.float64)
        if typ == "Boolean":
            x = x != 0.0
        elif vt.integer:
            x = np.rint(x)
        buf = np.ascontiguousarray(x.astype(vt.dtype))
        vr = (_c_uint * len(vrs))(*vrs)
        fn, args = self.typed_call(False, typ, vr, len(vrs), buf)
        self.check(fn(*args), f"set {typ}", None)

    def get_values(self, typ: str, vrs: Sequence[int], n_values: int) -> np.ndarray:
        """Get ``n_values`` values of the variables ``vrs`` of type ``typ``, as float64."""
        buf = np.zeros(n_values, dtype=self.types[typ].dtype)
        vr = (_c_uint * len(vrs))(*vrs)
        fn, args = self.typed_call(True, typ, vr, len(vrs), buf)
        self.check(fn(*args), f"get {typ}", None)
        return buf.astype(np.float64)

    # -- FMU state (the coupling scheme iterate) -------------------------------------------------
    def get_state(self, state: Any, t: float) -> Any:
        """Copy the instance's state into ``state`` (a handle an earlier call returned, which the
        FMU overwrites, or None for a new one) and return the handle."""
        assert self.state_calls is not None
        name = self.state_calls[0]
        handle = state if state is not None else c_void_p()
        fn = getattr(self.fmu.dll, name)
        fn.restype = c_int
        self.check(fn(self.comp, byref(handle)), name, t)
        return handle

    def set_state(self, state: Any, t: float) -> None:
        """Put the instance back into the state ``state`` (a handle of :meth:`get_state`)."""
        assert self.state_calls is not None
        name = self.state_calls[1]
        fn = getattr(self.fmu.dll, name)
        fn.restype = c_int
        self.check(fn(self.comp, state), name, t)

    def free_state(self, state: Any) -> None:
        """Free a handle of :meth:`get_state` (before the instance is freed); never raises."""
        if self.state_calls is None or self.fmu is None or state is None:
            return
        try:
            getattr(self.fmu.dll, self.state_calls[2])(self.comp, byref(state))
        except Exception:  # noqa: BLE001, S110 - teardown: the instance is freed next anyway
            pass

    # -- reuse between runs (cosim.fmi.reuse) ----------------------------------------------------
    def reset(self) -> None:
        """Terminate (when initialized) and reset the instance (:attr:`reset_call`): afterwards it
        is as just instantiated, ready for :meth:`initialize`.

        Raises
        ------
        FmuError
            The adapter cannot reset, or the FMU refused ``terminate`` or the reset.
        """
        if self.reset_call is None or self.fmu is None:
            raise errors.FmuError(f"{self.info.path}: block '{self.name}': this instance cannot be reset")
        if self.initialized:
            self.fmu.terminate()
            self.initialized = False
        fn = getattr(self.fmu.dll, self.reset_call)
        fn.restype = c_int
        self.check(fn(self.comp), self.reset_call, None)

    def check(self, status: int, what: str, t: float | None) -> None:
        """Raise when ``status`` is above Warning: FmuError before the run (``t`` None), else StepError."""
        if status > 1:
            label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
            detail = f"{what} returned {label}{recent_log(self.name)}"
            if t is None:
                raise errors.FmuError(f"{self.info.path}: block '{self.name}': {detail}")
            raise errors.StepError(t, self.name, detail)

    def close(self) -> None:
        """Terminate and free the instance; after a failure the first error is the one reported."""
        if self.fmu is None:
            return
        try:
            self.terminate_and_free()
        except Exception:  # noqa: BLE001, S110 - teardown after a failure: the first error is the one reported
            pass
        self.fmu = None
        self.comp = None
        self.initialized = False
