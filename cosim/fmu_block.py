"""FMU blocks: an FMI 2.0 or 3.0 Co-Simulation FMU stepped through fmpy with batched, preallocated calls."""

from __future__ import annotations

import collections
import ctypes
import shutil
import tempfile
import threading
from collections.abc import Mapping
from ctypes import POINTER, byref, c_double, c_int, c_uint
from pathlib import Path
from typing import Any

import numpy as np

from . import errors
from .blocks import Block
from .fmu_file import FmuInfo, PortMap, Requirement, check_fmu, extract_fmu, inspect_fmu, parse_mapping

__all__ = ["FmuBlock"]

_REAL = {"Real", "Float64"}
_OK_STATUS = 1  # OK and Warning pass; Discard, Error, Fatal stop the run
_LOG: dict[str, collections.deque[str]] = {}
_LIVE_ONCE: dict[str, str] = {}  # instantiation token -> block holding the only allowed instance
_LIVE_LOCK = threading.Lock()
_FMI2_CALLBACKS: Any = None


def _log_message(name: bytes | None, status: int, category: bytes | None, message: bytes | None) -> None:
    key = (name or b"").decode("utf-8", "replace")
    labels = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
    label = labels[status] if 0 <= status < len(labels) else str(status)
    text = (message or b"").decode("utf-8", "replace")
    _LOG.setdefault(key, collections.deque(maxlen=20)).append(f"[{label}] {text}")


def _fmi2_callbacks() -> Any:
    """One callbacks structure for all FMI 2.0 instances; messages are filed by instance name."""
    global _FMI2_CALLBACKS
    if _FMI2_CALLBACKS is None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: _log_message(name, status, cat, msg))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(cb))
        except (ImportError, OSError):  # no native proxy: messages come unformatted
            pass
        _FMI2_CALLBACKS = cb
    return _FMI2_CALLBACKS


def _vr_array(vs: list[Any]) -> Any:
    return (c_uint * len(vs))(*[v.valueReference for v in vs])


def _start_as_float(start) -> float:
    """A modelDescription start value (Real, Integer or Boolean text) as a float."""
    if start in (None, ""):
        return 0.0
    if isinstance(start, str) and start.strip().lower() in ("true", "false"):
        return 1.0 if start.strip().lower() == "true" else 0.0
    return float(start)


class FmuBlock(Block):
    """A Co-Simulation FMU as a block.

    Ports are the FMU's numeric input and output variables under our names (a ``mapping`` renames
    vendor variables and converts units: ours = ``scale * vendor + offset``). Value references are
    resolved once; each communication point costs at most one batched ``set``, one ``doStep`` and
    one batched ``get`` per phase, into buffers bound once.

    An output is direct feedthrough from an input only when the modelDescription's
    ``ModelStructure`` lists that input among the output's ``dependencies``; an output without a
    ``dependencies`` attribute is taken as not feedthrough (the usual case for Co-Simulation FMUs,
    whose outputs are computed by ``doStep``), unless ``feedthrough=True`` says otherwise.
    Integer and Boolean ports are carried as floats and never feedthrough.

    Parameters
    ----------
    name : str
        Block name.
    path : str or Path
        The ``.fmu`` file.
    step_size : float
        Communication step in seconds.
    mapping : mapping, optional
        ``{our_port: vendor_variable}`` or ``{our_port: {variable, scale, offset}}``.
    parameters : mapping of str to float, optional
        Parameter values set before initialization (our names).
    requirements : mapping of str to Requirement, optional
        Ports the system needs; all problems are listed at once when some are missing or wrong.
    feedthrough : bool, optional
        Override the feedthrough read from ``ModelStructure`` (``True``: all outputs depend on all
        inputs; ``False``: none does).
    allow_execution_tool : bool
        Accept an FMU that declares ``needsExecutionTool``.

    Raises
    ------
    FmuError
        The FMU cannot be used; the message lists every problem.
    """

    is_fmu = True

    def __init__(
        self,
        name: str,
        path: str | Path,
        step_size: float,
        mapping: Mapping[str, Any] | None = None,
        parameters: Mapping[str, float] | None = None,
        requirements: Mapping[str, Requirement] | None = None,
        feedthrough: bool | None = None,
        allow_execution_tool: bool = False,
    ) -> None:
        super().__init__(name, step_size)
        self.info: FmuInfo = inspect_fmu(path)
        self.mapping: dict[str, PortMap] = parse_mapping(mapping, where=f"block '{name}' mapping")
        self.parameters = dict(parameters or {})
        reqs = dict(requirements or {})
        for p in self.parameters:
            reqs.setdefault(p, Requirement("parameter"))
        problems = check_fmu(self.info, reqs, self.mapping, allow_execution_tool)
        if problems:
            raise errors.FmuError(f"{self.info.path}: cannot serve as block '{name}'", problems)
        md = self.info.description
        self.fmi3 = self.info.fmi_version.startswith("3")
        self.only_once = bool(getattr(md.coSimulation, "canBeInstantiatedOnlyOncePerProcess", False))
        self._vendor_of = {ours: pm.variable for ours, pm in self.mapping.items()}
        ours_of = {pm.variable: ours for ours, pm in self.mapping.items()}
        self._vars = {ours_of.get(v.name, v.name): v for v in md.modelVariables}
        self._declare_ports(md, feedthrough, ours_of)
        sv = self.start_values()
        self.bind(np.array([sv[n] for n in self.inputs]), np.zeros(len(self.outputs)))
        self._fmu: Any = None
        self._tmp: str | None = None
        self._holds_once = False

    # -- ports ------------------------------------------------------------------------------
    def _declare_ports(self, md: Any, override: bool | None, ours_of: dict[str, str]) -> None:
        def ours(v: Any) -> str:
            return ours_of.get(v.name, v.name)

        numeric = [v for v in md.modelVariables if v.type in _REAL | {"Integer", "Int32", "Int64", "Boolean"}]
        numeric = [v for v in numeric if not getattr(v, "dimensions", None)]
        ins = [v for v in numeric if v.causality == "input"]
        outs = [v for v in numeric if v.causality == "output"]
        deps: dict[str, frozenset[str]] = {}
        real_in = {ours(v) for v in ins if v.type in _REAL}
        for unknown in md.outputs:
            v = unknown.variable
            if v.type not in _REAL or unknown.dependencies is None:
                continue
            deps[ours(v)] = frozenset(ours(d) for d in unknown.dependencies if ours(d) in real_in)
        if override is True:
            deps = {ours(v): frozenset(real_in) for v in outs if v.type in _REAL}
        elif override is False:
            deps = {}
        ft_in = set().union(*deps.values()) if deps else set()
        r_in = [v for v in ins if v.type in _REAL]
        r_out = [v for v in outs if v.type in _REAL]
        in_ft = [v for v in r_in if ours(v) in ft_in]
        in_nft = [v for v in r_in if ours(v) not in ft_in]
        in_other = [v for v in ins if v.type not in _REAL]
        out_st = [v for v in r_out if not deps.get(ours(v))]
        out_ft = [v for v in r_out if deps.get(ours(v))]
        out_other = [v for v in outs if v.type not in _REAL]
        self._in_groups = (in_ft, in_nft, in_other)
        self._ours = ours
        self._out_vars = out_st + out_ft + out_other
        self.outputs = [ours(v) for v in self._out_vars]
        self.feedthrough = {o: deps.get(o, frozenset()) for o in self.outputs}
        self._n_out = (len(out_st), len(out_ft), len(out_other))
        self._vr_out_st, self._vr_out_ft = _vr_array(out_st), _vr_array(out_ft)
        self._other_out = [(v.type, v.valueReference) for v in out_other]
        pm_out = [self.mapping.get(n) for n in self.outputs]
        self._out_scale = np.array([p.scale if p else 1.0 for p in pm_out])
        self._out_offset = np.array([p.offset if p else 0.0 for p in pm_out])
        self._convert_out = bool(np.any(self._out_scale != 1.0) or np.any(self._out_offset != 0.0))
        self._layout_inputs(None)

    def _layout_inputs(self, driven: set[str] | None) -> None:
        ours = self._ours
        groups = [[v for v in g if driven is None or ours(v) in driven] for g in self._in_groups]
        idle = [v for g in self._in_groups for v in g if driven is not None and ours(v) not in driven]
        in_ft, in_nft, in_other = groups
        self._in_vars = in_ft + in_nft + in_other + idle
        self.inputs = [ours(v) for v in self._in_vars]
        self._n = (len(in_ft), len(in_nft), len(in_other), *self._n_out)
        self._vr_in_ft, self._vr_in_nft = _vr_array(in_ft), _vr_array(in_nft)
        self._vr_in_all = _vr_array(in_ft + in_nft)
        self._other_in = [(v.type, v.valueReference) for v in in_other]
        pm_in = [self.mapping.get(n) for n in self.inputs]
        self._in_scale = np.array([p.scale if p else 1.0 for p in pm_in])
        self._in_offset = np.array([p.offset if p else 0.0 for p in pm_in])
        self._convert_in = bool(np.any(self._in_scale != 1.0) or np.any(self._in_offset != 0.0))

    def select_inputs(self, driven: set[str]) -> None:
        """Set only the ``driven`` inputs (connected or changed by events) during the run.

        The others keep the value the FMU gives them; some FMUs refuse to have an input written
        at all once initialized (a pythonfmu crane asserts when its wire angle is set).
        """
        self._layout_inputs(set(driven))
        sv = self.start_values()
        self.bind(np.array([sv[n] for n in self.inputs]), np.zeros(len(self.outputs)))

    def start_values(self) -> dict[str, float]:
        values = {}
        for name, v in zip(self.inputs, self._in_vars):
            start = _start_as_float(v.start)
            pm = self.mapping.get(name)
            values[name] = start * pm.scale + pm.offset if pm else start
        return values

    def bind(self, u: np.ndarray, y: np.ndarray) -> None:
        super().bind(u, y)
        nif, nin, _, nos, nof, _ = self._n
        # vendor-unit input buffer (a copy only when some port converts units)
        self._u_vendor = np.empty_like(u) if self._convert_in else u
        pd = POINTER(c_double)
        self._p_in_ft = self._u_vendor[:nif].ctypes.data_as(pd)
        self._p_in_nft = self._u_vendor[nif : nif + nin].ctypes.data_as(pd)
        self._p_out_st = y[:nos].ctypes.data_as(pd)
        self._p_out_ft = y[nos : nos + nof].ctypes.data_as(pd)
        # what advance() sets in one batched call: all real inputs, or only the non-feedthrough
        # ones when exchange() already set the feedthrough ones
        if nof:
            self._adv = (self._vr_in_nft, nin, self._p_in_nft, nif)
        else:
            self._adv = (self._vr_in_all, nif + nin, self._u_vendor[: nif + nin].ctypes.data_as(pd), 0)

    # -- life cycle -------------------------------------------------------------------------
    def setup(self, t0: float) -> None:
        md = self.info.description
        token = f"{md.guid}:{md.coSimulation.modelIdentifier}"
        if self.only_once:
            with _LIVE_LOCK:
                holder = _LIVE_ONCE.get(token)
                if holder is not None:
                    raise errors.FmuError(
                        f"{self.info.path}: canBeInstantiatedOnlyOncePerProcess is true and block "
                        f"'{holder}' already holds the one instance; block '{self.name}' cannot get a second"
                    )
                _LIVE_ONCE[token] = self.name
                self._holds_once = True
        self._token = token
        self._tmp = tempfile.mkdtemp(prefix=f"cosim-{self.name}-")
        extract_fmu(self.info, self._tmp)
        _LOG[self.name] = collections.deque(maxlen=20)
        try:
            self._instantiate(t0)
        except errors.CosimError:
            raise
        except Exception as exc:  # fmpy raises plain Exception / FMICallException
            raise errors.FmuError(f"{self.info.path}: block '{self.name}' failed to initialize: {exc}{self._recent_log()}") from exc

    def _instantiate(self, t0: float) -> None:
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        md = self.info.description
        kwargs = dict(
            guid=md.guid,
            unzipDirectory=self._tmp,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        if self.fmi3:
            fmu = FMU3Slave(**kwargs)
            fmu.instantiate(logMessage=lambda env, status, cat, msg: _log_message(self.name.encode(), status, cat, msg))
        else:
            fmu = FMU2Slave(**kwargs)
            fmu.instantiate(callbacks=_fmi2_callbacks())
        self._fmu = fmu
        self._comp = fmu.component
        if not self.fmi3:
            fmu.setupExperiment(startTime=t0)
        self._set_by_name(self.parameters)
        self._push_inputs_all()
        if self.fmi3:
            fmu.enterInitializationMode(startTime=t0)
            fmu.exitInitializationMode()
            fmu.enterStepMode()
        else:
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        dll = fmu.dll
        if self.fmi3:
            self._c_set, self._c_get, self._c_step = dll.fmi3SetFloat64, dll.fmi3GetFloat64, dll.fmi3DoStep
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last_t = c_double()
        else:
            self._c_set, self._c_get, self._c_step = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
        for fn in (self._c_set, self._c_get):
            fn.restype = c_int
        self._c_step.restype = c_int

    def close(self) -> None:
        fmu = getattr(self, "_fmu", None)
        self._fmu = None
        if fmu is not None:
            for call in (fmu.terminate, fmu.freeInstance):
                try:
                    call()
                except Exception:  # teardown after a failure: the first error is the one reported
                    break
        if getattr(self, "_holds_once", False):
            with _LIVE_LOCK:
                _LIVE_ONCE.pop(self._token, None)
            self._holds_once = False
        if getattr(self, "_tmp", None) is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    # -- stepping ---------------------------------------------------------------------------
    def _check(self, status: int, what: str, t: float) -> None:
        if status > _OK_STATUS:
            label = {2: "Discard", 3: "Error", 4: "Fatal"}.get(status, str(status))
            raise errors.StepError(t, self.name, f"{what} returned {label}{self._recent_log()}")

    def _set_real(self, vr: Any, n: int, ptr: Any, t: float) -> None:
        if n:
            st = self._c_set(self._comp, vr, n, ptr, n) if self.fmi3 else self._c_set(self._comp, vr, n, ptr)
            self._check(st, "set", t)

    def _get_real(self, vr: Any, n: int, ptr: Any, t: float) -> None:
        if n:
            st = self._c_get(self._comp, vr, n, ptr, n) if self.fmi3 else self._c_get(self._comp, vr, n, ptr)
            self._check(st, "get", t)

    def _to_vendor(self, lo: int, hi: int) -> None:
        if self._convert_in:
            np.subtract(self.u[lo:hi], self._in_offset[lo:hi], out=self._u_vendor[lo:hi])
            np.divide(self._u_vendor[lo:hi], self._in_scale[lo:hi], out=self._u_vendor[lo:hi])

    def _to_ours(self, lo: int, hi: int) -> None:
        if self._convert_out:
            y = self.y[lo:hi]
            np.multiply(y, self._out_scale[lo:hi], out=y)
            np.add(y, self._out_offset[lo:hi], out=y)

    def read_state_outputs(self, t: float) -> None:
        n = self._n[3]
        if n:
            if self.fmi3:
                st = self._c_get(self._comp, self._vr_out_st, n, self._p_out_st, n)
            else:
                st = self._c_get(self._comp, self._vr_out_st, n, self._p_out_st)
            if st > _OK_STATUS:
                self._check(st, "get", t)
        if self._other_out:
            self._get_other(t)
        if self._convert_out:
            self._to_ours(0, n)

    def exchange(self, t: float) -> None:
        nif, _, _, nos, nof, _ = self._n
        if nof:
            self._to_vendor(0, nif)
            self._set_real(self._vr_in_ft, nif, self._p_in_ft, t)
            self._get_real(self._vr_out_ft, nof, self._p_out_ft, t)
            self._to_ours(nos, nos + nof)

    def advance(self, t: float, h: float) -> None:
        vr, n, ptr, lo = self._adv
        if self._convert_in:
            self._to_vendor(lo, lo + n)
        comp = self._comp
        if self.fmi3:
            if n:
                self._check(self._c_set(comp, vr, n, ptr, n), "set", t)
            if self._other_in:
                self._set_other(t)
            f = self._flags
            st = self._c_step(comp, t, h, True, byref(f[0]), byref(f[1]), byref(f[2]), byref(self._last_t))
        else:
            if n:
                st = self._c_set(comp, vr, n, ptr)
                if st > _OK_STATUS:
                    self._check(st, "set", t)
            if self._other_in:
                self._set_other(t)
            st = self._c_step(comp, t, h, 1)
        if st > _OK_STATUS:
            self._check(st, f"doStep(t={t!r}, h={h!r})", t)

    # -- Integer / Boolean ports and parameters (slow path) ---------------------------------
    def _set_other(self, t: float) -> None:
        base = self._n[0] + self._n[1]
        for k, (typ, vr) in enumerate(self._other_in):
            self._set_value(typ, vr, float(self.u[base + k]))

    def _get_other(self, t: float) -> None:
        if not self.fmi3:
            self._get_other_fmi2(t)
            return
        base = self._n[3] + self._n[4]
        for k, (typ, vr) in enumerate(self._other_out):
            f = self._fmu
            if typ == "Boolean":
                self.y[base + k] = float(f.getBoolean([vr])[0])
            elif self.fmi3:
                self.y[base + k] = float((f.getInt64 if typ == "Int64" else f.getInt32)([vr])[0])
            else:
                self.y[base + k] = float(f.getInteger([vr])[0])

    def _get_other_fmi2(self, t: float) -> None:
        """FMI 2.0 Integer and Boolean outputs: one batched call per type (both are C ints)."""
        groups = getattr(self, "_other_groups", None)
        if groups is None:
            base = self._n[3] + self._n[4]
            groups = []
            for typ, fn in (("Boolean", self._fmu.dll.fmi2GetBoolean),
                            ("Integer", self._fmu.dll.fmi2GetInteger)):
                idx = [base + k for k, (ty, _) in enumerate(self._other_out) if ty == typ]
                if idx:
                    vrs = [vr for ty, vr in self._other_out if ty == typ]
                    fn.restype = c_int
                    vr_arr = (ctypes.c_uint * len(vrs))(*vrs)
                    view = np.zeros(len(vrs), dtype=np.intc)
                    buf = view.ctypes.data_as(POINTER(c_int))
                    groups.append((fn, vr_arr, len(vrs), buf, view, slice(idx[0], idx[-1] + 1)
                                   if idx == list(range(idx[0], idx[-1] + 1)) else np.array(idx)))
            self._other_groups = groups
        comp, y = self._comp, self.y
        for fn, vr_arr, n, buf, view, where in groups:
            st = fn(comp, vr_arr, n, buf)
            if st > _OK_STATUS:
                self._check(st, "get", t)
            y[where] = view

    def _set_value(self, typ: str, vr: int, value: float) -> None:
        f = self._fmu
        if typ in _REAL:
            (f.setFloat64 if self.fmi3 else f.setReal)([vr], [value])
        elif typ == "Boolean":
            f.setBoolean([vr], [bool(value)])
        elif self.fmi3:
            (f.setInt64 if typ == "Int64" else f.setInt32)([vr], [int(round(value))])
        else:
            f.setInteger([vr], [int(round(value))])

    def _set_by_name(self, values: Mapping[str, float]) -> None:
        for ours, value in values.items():
            v = self._vars[ours]
            pm = self.mapping.get(ours)
            self._set_value(v.type, v.valueReference, (float(value) - pm.offset) / pm.scale if pm else float(value))

    def _push_inputs_all(self) -> None:
        n_driven = self._n[0] + self._n[1] + self._n[2]
        for k, v in enumerate(self._in_vars[:n_driven]):
            pm = self.mapping.get(self.inputs[k])
            value = float(self.u[k])
            self._set_value(v.type, v.valueReference, (value - pm.offset) / pm.scale if pm else value)

    def parameter_names(self) -> list[str]:
        return [n for n, v in self._vars.items() if v.causality == "parameter" and v.variability == "tunable"]

    def variable_type(self, name: str) -> str | None:
        """The FMI type (``Real``, ``Float64``, ``Integer``, ``Boolean``...) of variable ``name`` (our name)."""
        v = self._vars.get(name)
        return None if v is None else str(v.type)

    def set_parameter(self, name: str, value: float) -> None:
        v = self._vars.get(name)
        if v is None or v.causality != "parameter":
            raise errors.ConnectionError(f"block '{self.name}': no parameter '{name}'")
        if v.variability != "tunable":
            raise errors.ConnectionError(
                f"block '{self.name}': parameter '{name}' is {v.variability}, only tunable ones change during a run"
            )
        self._set_by_name({name: value})

    def _recent_log(self) -> str:
        msgs = list(_LOG.get(self.name, ()))
        return ("; FMU log: " + " | ".join(msgs[-5:])) if msgs else ""

    def __del__(self) -> None:
        self.close()
