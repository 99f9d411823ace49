"""The FMI 3.0 Co-Simulation adapter: one fmi3 instance without event mode, its calling sequence and typed C calls."""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from ctypes import POINTER, byref, c_bool, c_double, c_int
from typing import Any

import numpy as np

from cosim import errors
from cosim.fmi.adapter import TYPES, FmuAdapter, VarType, log_message, recent_log

__all__ = ["Fmi3CsAdapter"]

_FMI3_TYPES = dict(TYPES)
_FMI3_TYPES["Boolean"] = VarType(np.bool_, "Boolean", True)  # fmi3Boolean is a C bool
_FMI3_TYPES["Enumeration"] = VarType(np.int64, "Int64", True)  # Enumerations travel as Int64
_C_OF: dict[type, type[ctypes._SimpleCData[Any]]] = {
    np.float64: c_double,
    np.float32: ctypes.c_float,
    np.int8: ctypes.c_int8,
    np.uint8: ctypes.c_uint8,
    np.int16: ctypes.c_int16,
    np.uint16: ctypes.c_uint16,
    np.int32: ctypes.c_int32,
    np.uint32: ctypes.c_uint32,
    np.int64: ctypes.c_int64,
    np.uint64: ctypes.c_uint64,
    np.bool_: c_bool,
}


class Fmi3CsAdapter(FmuAdapter):
    """An FMI 3.0 Co-Simulation instance, instantiated with ``eventModeUsed = false`` and
    ``earlyReturnAllowed = false``.

    Sequence: ``fmi3InstantiateCoSimulation`` -> parameters and start values (Instantiated) ->
    ``fmi3EnterInitializationMode(t0)`` -> ``fmi3ExitInitializationMode`` (now in Step Mode:
    without event mode, ``fmi3EnterStepMode`` would be an illegal call) -> ``fmi3DoStep``... ->
    ``fmi3Terminate`` -> ``fmi3FreeInstance``.

    Without event mode the FMU handles its events inside ``fmi3DoStep`` (FMI 3.0, 4.3.1); one that
    still sets ``eventHandlingNeeded`` or ``earlyReturn`` breaks that contract and the run stops
    with the reason. ``terminateSimulation`` true is a termination request.
    """

    types = _FMI3_TYPES
    state_calls = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState")
    reset_call = "fmi3Reset"

    def instantiate(self) -> None:
        from fmpy.fmi3 import FMU3Slave

        md = self.info.description
        fmu = self.load(FMU3Slave)
        name = self.name.encode()
        try:
            fmu.instantiate(
                eventModeUsed=False,
                earlyReturnAllowed=False,
                logMessage=lambda env, status, cat, msg: log_message(name, status, cat, msg),
            )
        except Exception as exc:  # fmpy: "Failed to instantiate FMU" when the call returns NULL
            fmu.freeLibrary()
            raise errors.FmuError(
                f"{self.info.path}: block '{self.name}': fmi3InstantiateCoSimulation returned NULL "
                f"(instantiationToken {md.guid!r}){recent_log(self.name)}"
            ) from exc
        self.fmu = fmu
        self.comp = fmu.component
        self._c_step = fmu.dll.fmi3DoStep
        self._c_step.restype = c_int
        self._flags = [c_bool() for _ in range(3)]
        self._last_t = c_double()
        self._step_args = (byref(self._flags[0]), byref(self._flags[1]), byref(self._flags[2]), byref(self._last_t))

    def initialize(self, t0: float, before_init: Callable[[], None]) -> None:
        fmu = self.fmu
        before_init()
        fmu.enterInitializationMode(tolerance=self.default_tolerance(), startTime=t0)
        fmu.exitInitializationMode()
        self.initialized = True

    def float64_call(self, get: bool, vrs: Any, n_vrs: int, n_values: int, ptr: Any) -> tuple[Any, tuple]:
        fn = self.fmu.dll.fmi3GetFloat64 if get else self.fmu.dll.fmi3SetFloat64
        fn.restype = c_int
        return fn, (self.comp, vrs, n_vrs, ptr, n_values)

    def typed_call(self, get: bool, typ: str, vrs: Any, n_vrs: int, buffer: np.ndarray) -> tuple[Any, tuple]:
        vt = self.types[typ]
        fn = getattr(self.fmu.dll, f"fmi3{'Get' if get else 'Set'}{vt.suffix}")
        fn.restype = c_int
        ptr = buffer.ctypes.data_as(POINTER(_C_OF[np.dtype(vt.dtype).type]))
        return fn, (self.comp, vrs, n_vrs, ptr, buffer.size)

    def do_step(self, t: float, h: float) -> None:
        st = self._c_step(self.comp, t, h, True, *self._step_args)
        if st > 1 or self._flags[0].value or self._flags[1].value or self._flags[2].value:
            self.step_failed(st, t, h)

    def native_step(self) -> Any:
        """``fmi3DoStep`` for :mod:`cosim.fmi.group`, which calls it as :meth:`do_step` does
        (``native_flags`` are where it writes the flags)."""
        return self._c_step

    def native_flags(self) -> tuple[list[Any], Any]:
        """The ``eventHandlingNeeded``, ``terminateSimulation``, ``earlyReturn`` flags and
        ``lastSuccessfulTime`` that :meth:`step_failed` reads."""
        return self._flags, self._last_t

    def step_failed(self, st: int, t: float, h: float) -> None:
        """Raise for a ``fmi3DoStep`` that returned ``st`` > Warning or set a flag: a StepError
        or a termination request."""
        f = self._flags
        if f[1].value and st in (0, 1, 2):  # OK, Warning, Discard: the FMU asks to end (FMI 3.0 4.2.4)
            raise errors.TerminationRequested(
                self._last_t.value, self.name, f"fmi3DoStep(t={t!r}, h={h!r}) set terminateSimulation"
            )
        if st > 1:
            self.check(st, f"doStep(t={t!r}, h={h!r})", t)
        if f[0].value or f[2].value:
            what = "eventHandlingNeeded" if f[0].value else "earlyReturn"
            raise errors.StepError(
                t,
                self.name,
                (
                    f"fmi3DoStep set {what} although the FMU was instantiated with eventModeUsed = false and "
                    f"earlyReturnAllowed = false (it must then handle its events inside doStep){recent_log(self.name)}"
                ),
            )
