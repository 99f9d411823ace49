"""The FMI 2.0 Co-Simulation adapter: one fmi2 slave instance, its calling sequence and typed C calls."""

from __future__ import annotations

from collections.abc import Callable
from ctypes import CFUNCTYPE, POINTER, byref, c_char_p, c_double, c_int, c_void_p
from typing import Any

import numpy as np

from cosim import errors
from cosim.fmi.adapter import FmuAdapter, log_message, recent_log

__all__ = ["Fmi2CsAdapter"]

_CALLBACKS: Any = None
_TARGET: Any = None
#: The proxy's target: (componentEnvironment, instanceName, status, category, formatted message).
_TextLoggerTYPE = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
_FMI2_DISCARD = 2
_FMI2_TERMINATED = 3  # fmi2StatusKind fmi2Terminated
_FMI2_LAST_SUCCESSFUL_TIME = 2  # fmi2StatusKind fmi2LastSuccessfulTime


def _callbacks() -> Any:
    """One callbacks structure for all FMI 2.0 instances; messages are filed by instance name.

    Nothing in it can be re-pointed or freed by anyone else while an FMU holds it: the logger is
    our own native proxy (``cosim/fmi/native/fmi2_logger.c``, which formats the variadic message)
    whose one target is a Python callback kept for the life of the process, and memory comes
    from the C library's ``calloc``/``free`` themselves, not through Python. (fmpy's
    ``addLoggerProxy`` keeps one process-wide target, which ``fmpy.simulate_fmu(logger=...)``
    re-points and then frees: an FMU of ours logging after that called freed memory.) Without a
    C compiler the logger is the Python callback itself and messages come unformatted.
    """
    global _CALLBACKS, _TARGET
    if _CALLBACKS is None:
        import ctypes

        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        from cosim.fmi.native import load_helper

        cb = fmi2CallbackFunctions()
        target = _TextLoggerTYPE(lambda env, name, status, cat, msg: log_message(name, status, cat, msg))
        lib = load_helper("fmi2_logger")
        if lib is not None:
            lib.cosim_fmi2_set_target.argtypes = [_TextLoggerTYPE]
            lib.cosim_fmi2_set_target.restype = None
            lib.cosim_fmi2_set_target(target)
            cb.logger = ctypes.cast(lib.cosim_fmi2_logger, fmi2CallbackLoggerTYPE)
        else:
            cb.logger = ctypes.cast(target, fmi2CallbackLoggerTYPE)
        cb.allocateMemory = ctypes.cast(calloc, fmi2CallbackAllocateMemoryTYPE)
        cb.freeMemory = ctypes.cast(free, fmi2CallbackFreeMemoryTYPE)
        _TARGET = (target, lib)  # kept alive with the structure, for as long as the process runs
        _CALLBACKS = cb
    return _CALLBACKS


class Fmi2CsAdapter(FmuAdapter):
    """An FMI 2.0 Co-Simulation slave.

    Sequence: ``fmi2Instantiate`` -> ``fmi2SetupExperiment(t0, the DefaultExperiment's tolerance)``
    -> parameters and start values -> ``fmi2EnterInitializationMode`` -> ``fmi2ExitInitializationMode``
    -> ``fmi2DoStep``...
    -> ``fmi2Terminate`` -> ``fmi2FreeInstance``. A ``fmi2DoStep`` that returns ``fmi2Discard``
    with ``fmi2GetBooleanStatus(fmi2Terminated)`` true is a termination request.
    """

    state_calls = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate")
    reset_call = "fmi2Reset"

    def instantiate(self) -> None:
        from fmpy.fmi2 import FMU2Slave

        md = self.info.description
        fmu = self.load(FMU2Slave)
        try:
            fmu.instantiate(callbacks=_callbacks())
        except Exception as exc:  # fmpy: "Failed to instantiate FMU" when fmi2Instantiate returns NULL
            fmu.freeLibrary()
            raise errors.FmuError(
                f"{self.info.path}: block '{self.name}': fmi2Instantiate returned NULL (guid "
                f"{md.guid!r}){recent_log(self.name)}"
            ) from exc
        self.fmu = fmu
        self.comp = fmu.component
        dll = fmu.dll
        self._c_step = dll.fmi2DoStep
        self._c_step.restype = c_int

    def initialize(self, t0: float, before_init: Callable[[], None]) -> None:
        fmu = self.fmu
        fmu.setupExperiment(tolerance=self.default_tolerance(), startTime=t0)
        before_init()
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        self.initialized = True

    def float64_call(self, get: bool, vrs: Any, n_vrs: int, n_values: int, ptr: Any) -> tuple[Any, tuple]:
        fn = self.fmu.dll.fmi2GetReal if get else self.fmu.dll.fmi2SetReal
        fn.restype = c_int
        return fn, (self.comp, vrs, n_vrs, ptr)

    def typed_call(self, get: bool, typ: str, vrs: Any, n_vrs: int, buffer: np.ndarray) -> tuple[Any, tuple]:
        vt = self.types[typ]
        fn = getattr(self.fmu.dll, f"fmi2{'Get' if get else 'Set'}{vt.suffix}")
        fn.restype = c_int
        ptr = buffer.ctypes.data_as(POINTER(c_double if vt.suffix == "Real" else c_int))
        return fn, (self.comp, vrs, n_vrs, ptr)

    def do_step(self, t: float, h: float) -> None:
        st = self._c_step(self.comp, t, h, 1)
        if st > 1:
            self.step_failed(st, t, h)

    def native_step(self) -> Any:
        """``fmi2DoStep`` for :mod:`cosim.fmi.group`, which calls it as :meth:`do_step` does."""
        return self._c_step

    def step_failed(self, st: int, t: float, h: float) -> None:
        """Raise for ``fmi2DoStep`` status ``st`` > Warning: a termination request or a StepError."""
        if st == _FMI2_DISCARD and self._terminated():
            last = c_double(t)
            self.fmu.dll.fmi2GetRealStatus(self.comp, _FMI2_LAST_SUCCESSFUL_TIME, byref(last))
            raise errors.TerminationRequested(
                last.value, self.name, f"fmi2DoStep(t={t!r}, h={h!r}) returned Discard with fmi2Terminated"
            )
        self.check(st, f"doStep(t={t!r}, h={h!r})", t)

    def _terminated(self) -> bool:
        value = c_int(0)
        fn = self.fmu.dll.fmi2GetBooleanStatus
        fn.restype = c_int
        return fn(self.comp, _FMI2_TERMINATED, byref(value)) <= 1 and bool(value.value)
