"""Blocks and their ports: the interface every participant in a co-simulation offers the master."""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from cosim import errors

__all__ = [
    "Block",
    "PythonBlock",
    "FunctionBlock",
    "expand_ports",
    "parse_port_ref",
    "split_index",
    "copy_attributes",
    "restore_attributes",
]

_INDEXED = re.compile(r"^(?P<base>[^\[\]]+)\[(?P<index>\d+)\]$")


def split_index(name: str) -> tuple[str, int | None]:
    """Split a scalar port name into its base name and its 1-based index.

    Examples
    --------
    >>> split_index("q[3]")
    ('q', 3)
    >>> split_index("F_x")
    ('F_x', None)
    """
    m = _INDEXED.match(name)
    if m is None:
        return name, None
    return m.group("base"), int(m.group("index"))


def expand_ports(spec: Mapping[str, int] | Sequence[str]) -> list[str]:
    """Expand a port declaration into scalar port names, in order.

    Parameters
    ----------
    spec : mapping of str to int, or sequence of str
        ``{"q": 7, "F_x": 1}`` gives ``q[1]..q[7], F_x``; a size of 1 gives a scalar port without
        an index. A sequence is taken as scalar names as they are.

    Examples
    --------
    >>> expand_ports({"q": 2, "F_x": 1})
    ['q[1]', 'q[2]', 'F_x']
    """
    if not isinstance(spec, Mapping):
        return [str(s) for s in spec]
    names: list[str] = []
    for base, size in spec.items():
        size = int(size)
        if size < 1:
            raise errors.WiringError(f"port '{base}': size must be >= 1, got {size}")
        names.extend([base] if size == 1 else [f"{base}[{i}]" for i in range(1, size + 1)])
    return names


def parse_port_ref(ref: str) -> tuple[str, str]:
    """Split ``"block.port"`` into ``("block", "port")``; the port may be indexed or whole.

    Examples
    --------
    >>> parse_port_ref("plant.q[6]")
    ('plant', 'q[6]')
    """
    block, sep, port = ref.partition(".")
    if not sep or not block or not port:
        raise errors.WiringError(f"'{ref}': expected 'block.port' (for example 'plant.q[1]')")
    return block, port


class Block:
    """Base class of everything the master steps.

    A block has scalar input and output ports (array ports are scalars ``name[i]`` that a
    connection may address whole as ``name``), a communication step, and a direct-feedthrough
    relation telling which outputs depend on the current value of which inputs. The master calls,
    at each of the block's communication points ``t``:

    1. :meth:`read_state_outputs` (outputs that depend on no input at ``t``),
    2. :meth:`exchange` in signal-flow order (inputs that feed through are set, feedthrough
       outputs read),
    3. :meth:`advance` from ``t`` to ``t + step_size`` (the remaining inputs are set first).

    Subclasses fill :attr:`inputs`, :attr:`outputs`, :attr:`step_size` and :attr:`feedthrough`.
    Buffers ``u`` (inputs, in :attr:`inputs` order) and ``y`` (outputs, in :attr:`outputs` order)
    are preallocated views bound once by :meth:`bind`.
    """

    #: Scalar input port names.
    inputs: list[str]
    #: Scalar output port names.
    outputs: list[str]
    #: Communication step in seconds.
    step_size: float
    #: For each output, the set of inputs it depends on directly.
    feedthrough: dict[str, frozenset[str]]
    #: Whether the block is an FMU (for the step counts in timing.json).
    is_fmu: bool = False
    #: The names of the attributes that hold the state of a block written in Python, for a rollback
    #: (:meth:`save_state`; the coupling scheme iterate): ``None`` (the default) when not declared,
    #: ``()`` for a block without state.
    state_attributes: tuple[str, ...] | None = None

    def __init__(self, name: str, step_size: float) -> None:
        if not name or "." in name:
            raise errors.WiringError(f"block name '{name}': must be non-empty and without '.'")
        if not (step_size > 0.0 and np.isfinite(step_size)):
            raise errors.WiringError(f"block '{name}': step size must be > 0, got {step_size}")
        self.name = name
        self.step_size = float(step_size)
        self.inputs = []
        self.outputs = []
        self.feedthrough = {}
        self.u = np.zeros(0)
        self.y = np.zeros(0)

    # -- set-up -----------------------------------------------------------------------------
    def start_values(self) -> dict[str, float]:
        """Return the value each unconnected input holds until an event changes it."""
        return {}

    def bind(self, u: np.ndarray, y: np.ndarray) -> None:
        """Bind the preallocated input and output buffers (views owned by the master)."""
        self.u = u
        self.y = y

    def select_inputs(self, driven: set[str]) -> None:
        """Told once, before :meth:`bind`, which inputs the system drives (connections, events)."""

    def setup(self, t0: float) -> None:
        """Instantiate and initialize at start time ``t0``; outputs at ``t0`` are then readable."""

    def close(self) -> None:
        """Release resources; safe to call twice and after a failed :meth:`setup`."""

    # -- stepping ---------------------------------------------------------------------------
    def read_state_outputs(self, t: float) -> None:
        """Write the outputs that depend on no current input into ``y``."""

    def exchange(self, t: float) -> None:
        """Consume the feedthrough inputs in ``u`` and write the feedthrough outputs into ``y``."""

    def advance(self, t: float, h: float) -> None:
        """Step from ``t`` to ``t + h`` with the inputs in ``u``."""

    def advance_all(self, t: float, h: float) -> None:
        """:meth:`advance` with every input in ``u`` taken anew, the feedthrough ones included
        (a coupling scheme, :mod:`cosim.coupling`, changes inputs between exchange and advance);
        the default is :meth:`advance`, for blocks that read ``u`` only when they compute."""
        self.advance(t, h)

    # -- saving and restoring the state (the coupling scheme iterate) ------------------------
    def can_save_state(self) -> bool:
        """Whether :meth:`save_state` and :meth:`restore_state` work: when the block declares
        :attr:`state_attributes`, or a subclass overrides both (it says how to copy its state)."""
        cls = type(self)
        overrides = cls.save_state is not Block.save_state and cls.restore_state is not Block.restore_state
        return overrides or self.state_attributes is not None

    def save_state(self, t: float) -> None:
        """Keep the block's state at ``t`` (one slot: a later call overwrites it).

        The default copies the attributes named in :attr:`state_attributes` (:func:`copy_attributes`:
        numpy arrays copied, anything else deep-copied); a block without them cannot be rolled back.

        Examples
        --------
        >>> class Sum(PythonBlock):
        ...     input_ports, output_ports = {"x": 1}, {"s": 1}
        ...     state_attributes = ("total",)
        ...     def __init__(self, name, step_size):
        ...         super().__init__(name, step_size)
        ...         self.total = np.zeros(1)
        ...     def step(self, t, inputs):
        ...         self.total += inputs["x"]
        ...         return {"s": float(self.total[0])}
        >>> b = Sum("sum", 0.1)
        >>> b.step(0.0, {"x": 2.0})["s"], b.can_save_state()
        (2.0, True)
        >>> b.save_state(0.1)
        >>> b.step(0.1, {"x": 5.0})["s"]
        7.0
        >>> b.restore_state(0.1)
        >>> b.step(0.1, {"x": 1.0})["s"]
        3.0
        """
        if self.state_attributes is None:
            raise errors.WiringError(f"block '{self.name}': cannot save its state (it declares no state_attributes)")
        self._saved_state = copy_attributes(self, self.state_attributes)

    def restore_state(self, t: float) -> None:
        """Go back to the state the last :meth:`save_state` kept (the master then steps again from ``t``;
        the same state may be restored again). The default writes back :attr:`state_attributes`
        (:func:`restore_attributes`: a numpy array in place, so views of it and pointers into it stay valid)."""
        saved = getattr(self, "_saved_state", None)
        if self.state_attributes is None or saved is None:
            raise errors.WiringError(f"block '{self.name}': cannot restore its state (none saved)")
        restore_attributes(self, saved)

    # -- changes during a run ---------------------------------------------------------------
    def set_parameter(self, name: str, value: float) -> None:
        """Change a parameter during the run (events); the default refuses."""
        raise errors.WiringError(f"block '{self.name}': has no tunable parameter '{name}'")

    def parameter_names(self) -> list[str]:
        """Return the names :meth:`set_parameter` accepts."""
        return []

    # -- helpers ----------------------------------------------------------------------------
    def needs_exchange(self) -> bool:
        """Whether :meth:`exchange` does anything (the master skips it otherwise)."""
        return bool(self.feedthrough_outputs())

    def exchange_outputs(self) -> list[str]:
        """Outputs that :meth:`exchange` writes (blocks reading them must come later)."""
        return self.feedthrough_outputs()

    def exchange_inputs(self) -> list[str]:
        """Inputs that :meth:`exchange` reads (their producers must come earlier)."""
        return self.feedthrough_inputs()

    def reads_inputs_early(self) -> bool:
        """Whether :meth:`read_state_outputs` reads ``u`` (the master then gathers it first)."""
        return False

    def step_calls(
        self,
    ) -> tuple[Callable[[float], None] | None, Callable[[float], None] | None, Callable[[float, float], None] | None]:
        """The callables the master calls for :meth:`read_state_outputs`, :meth:`exchange` and
        :meth:`advance` during a run, ``None`` for a phase that does nothing (the master then skips
        it and its input gathering). Asked once per run, after :meth:`setup`; a subclass may hand
        out cheaper equivalents (bound once) of its methods.
        """
        cls = type(self)
        read = None if cls.read_state_outputs is Block.read_state_outputs else self.read_state_outputs
        advance = None if cls.advance is Block.advance else self.advance
        return read, self.exchange if self.needs_exchange() else None, advance

    def native_block(self) -> tuple[int, int] | None:
        """``(step, ctx)``: the addresses of a C function and its context when the block is a
        *native block* (cosim/README.md, "Native blocks"), else None (the default).

        ``int step(void *ctx, double t, const double *in, double *out)`` is then the whole of
        the block's phase (:meth:`exchange` for a block with feedthrough, else
        :meth:`read_state_outputs`; the block has no :meth:`advance`): ``in`` holds
        ``len(inputs)`` doubles in :attr:`inputs` order, ``out`` receives ``len(outputs)``
        doubles in :attr:`outputs` order, and it returns 0, or a nonzero code that
        :meth:`native_failed` turns into the error. The master's compiled loop
        (:mod:`cosim.fmi.group`) then calls it with the FMUs around it, without Python; the
        block's Python phase must compute the same (ideally by calling the same function).
        """
        return None

    def native_failed(self, code: int, t: float) -> None:
        """Raise the error of :meth:`native_block`'s step returning the nonzero ``code`` at ``t``."""
        raise errors.StepError(t, self.name, f"the native step returned {code}")

    def feedthrough_inputs(self) -> list[str]:
        """Inputs on which some output depends directly, in :attr:`inputs` order."""
        used = set().union(*self.feedthrough.values()) if self.feedthrough else set()
        return [i for i in self.inputs if i in used]

    def feedthrough_outputs(self) -> list[str]:
        """Outputs that depend directly on some input, in :attr:`outputs` order."""
        return [o for o in self.outputs if self.feedthrough.get(o)]

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.name!r}, step_size={self.step_size}, "
            f"inputs={len(self.inputs)}, outputs={len(self.outputs)})"
        )


class PythonBlock(Block):
    """A block written in Python: declared ports and ``step(t, inputs) -> outputs``.

    Subclasses declare ``input_ports`` and ``output_ports`` as ``{base_name: size}`` and implement
    :meth:`step`. State lives in the object. Every output depends directly on every input (the
    controller sees this step's measurements) unless ``direct_feedthrough = False`` is declared:
    then the block's outputs at ``t`` must not depend on its inputs at ``t``, and the master may
    call it before the blocks that feed it (it then sees their previous values).

    Examples
    --------
    >>> class Gain(PythonBlock):
    ...     input_ports = {"x": 2}
    ...     output_ports = {"y": 2}
    ...     def step(self, t, inputs):
    ...         return {"y": 3.0 * inputs["x"]}
    >>> g = Gain("gain", step_size=0.01)
    >>> g.inputs, g.outputs
    (['x[1]', 'x[2]'], ['y[1]', 'y[2]'])
    """

    input_ports: Mapping[str, int] = {}
    output_ports: Mapping[str, int] = {}
    direct_feedthrough: bool = True

    def __init__(self, name: str, step_size: float, start: Mapping[str, Any] | None = None) -> None:
        super().__init__(name, step_size)
        self.inputs = expand_ports(self.input_ports)
        self.outputs = expand_ports(self.output_ports)
        deps = frozenset(self.inputs) if self.direct_feedthrough else frozenset()
        self.feedthrough = {o: deps for o in self.outputs}
        self._start = dict(start) if start is not None else {}
        self._in_slices = _slices(self.input_ports)
        self._out_slices = _slices(self.output_ports)
        self._in_view: dict[str, Any] = {}
        self._scalar_in = [(b, sl.start) for b, (sl, size) in self._in_slices.items() if size == 1]
        self._out_index = {b: sl.start if size == 1 else sl for b, (sl, size) in self._out_slices.items()}

    def start_values(self) -> dict[str, float]:
        values: dict[str, float] = {}
        for base, (sl, size) in self._in_slices.items():
            v = np.broadcast_to(np.asarray(self._start.get(base, 0.0), dtype=float), (size,))
            names = self.inputs[sl]
            values.update(zip(names, (float(x) for x in v)))
        return values

    def bind(self, u: np.ndarray, y: np.ndarray) -> None:
        super().bind(u, y)
        self._in_view = {base: u[sl] for base, (sl, size) in self._in_slices.items() if size > 1}

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        """Compute the outputs at ``t`` from the inputs at ``t`` and update the internal state.

        Parameters
        ----------
        t : float
            Simulated time of this communication point.
        inputs : mapping
            Array ports as read-only numpy views, scalar ports as floats.

        Returns
        -------
        mapping
            Values for the output ports (scalars or sequences); omitted outputs keep their value.
        """
        raise NotImplementedError

    def _call(self, t: float) -> None:
        inputs = dict(self._in_view)
        u = self.u
        for base, i in self._scalar_in:
            inputs[base] = float(u[i])
        try:
            out = self.step(t, inputs)
        except errors.CosimError:
            raise
        except Exception as exc:  # a user's block may raise anything: name it and the time
            raise errors.StepError(t, self.name, f"{type(exc).__name__}: {exc}") from exc
        if out is None:
            return
        y, index = self.y, self._out_index
        for key, value in out.items():
            try:
                at = index[key]
                if type(at) is int and isinstance(value, float):  # a scalar port: the cheaper item write
                    y[at] = value
                else:
                    y[self._out_slices[key][0]] = value
            except KeyError:
                raise errors.StepError(
                    t, self.name, f"returned unknown output '{key}' (declared: {sorted(index)})"
                ) from None

    def needs_exchange(self) -> bool:
        return self.direct_feedthrough

    def reads_inputs_early(self) -> bool:
        return not self.direct_feedthrough

    def exchange_outputs(self) -> list[str]:
        return list(self.outputs) if self.direct_feedthrough else []

    def exchange_inputs(self) -> list[str]:
        return list(self.inputs) if self.direct_feedthrough else []

    def exchange(self, t: float) -> None:
        if self.direct_feedthrough:
            self._call(t)

    def read_state_outputs(self, t: float) -> None:
        if not self.direct_feedthrough:
            self._call(t)

    def step_calls(
        self,
    ) -> tuple[Callable[[float], None] | None, Callable[[float], None] | None, Callable[[float, float], None] | None]:
        read, exchange, advance = super().step_calls()
        cls = type(self)
        if cls.exchange is not PythonBlock.exchange or cls.read_state_outputs is not PythonBlock.read_state_outputs:
            return read, exchange, advance  # a subclass that overrides the phases is called as it is
        if self.direct_feedthrough:
            return None, self._call, advance
        return self._call, None, advance


class FunctionBlock(PythonBlock):
    """A :class:`PythonBlock` around a plain callable ``fn(t, inputs) -> outputs``.

    Examples
    --------
    >>> b = FunctionBlock("src", 0.01, {}, {"w": 1}, lambda t, u: {"w": 2.0 * t})
    >>> b.outputs
    ['w']
    """

    def __init__(
        self,
        name: str,
        step_size: float,
        input_ports: Mapping[str, int],
        output_ports: Mapping[str, int],
        fn: Callable[[float, Mapping[str, Any]], Mapping[str, Any]],
        start: Mapping[str, Any] | None = None,
        direct_feedthrough: bool = True,
    ) -> None:
        self.input_ports = dict(input_ports)
        self.output_ports = dict(output_ports)
        self.direct_feedthrough = direct_feedthrough
        self._fn = fn
        super().__init__(name, step_size, start)

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        return self._fn(t, inputs)


def copy_attributes(obj: Any, names: Sequence[str] | None = None) -> dict[str, Any]:
    """A copy of the attributes ``names`` of ``obj`` (default: every numpy array and every plain
    value in ``vars(obj)``: numbers, strings, None, and tuples, lists and dicts of them) for
    :func:`restore_attributes`: numpy arrays are copied, anything else deep-copied.

    Examples
    --------
    >>> class Law:
    ...     def __init__(self):
    ...         self.z, self.last, self.gain, self.fn = np.zeros(2), None, 3.0, print
    >>> sorted(copy_attributes(Law()))
    ['gain', 'last', 'z']
    """
    if names is None:
        names = [k for k, v in vars(obj).items() if isinstance(v, np.ndarray) or _plain(v)]
    return {n: _copy(getattr(obj, n)) for n in names}


def restore_attributes(obj: Any, saved: Mapping[str, Any]) -> None:
    """Write back the attributes :func:`copy_attributes` kept: into a numpy array of the same shape and
    type in place (views of it, and C code holding its address, see the restored values; a read-only
    one is left alone when it holds the saved values), anything else as a fresh deep copy (``saved``
    stays usable for another restore).

    Examples
    --------
    >>> class Law:
    ...     def __init__(self):
    ...         self.z, self.last = np.zeros(2), None
    >>> law = Law()
    >>> view, saved = law.z[1:], copy_attributes(law)
    >>> law.z += 4.0; law.last = (1.0, 2.0)
    >>> restore_attributes(law, saved)
    >>> view.tolist(), law.last
    ([0.0], None)
    """
    for name, value in saved.items():
        now = getattr(obj, name, None)
        if isinstance(value, np.ndarray) and isinstance(now, np.ndarray) and now.shape == value.shape:
            if now.flags.writeable and now.dtype == value.dtype:
                now[...] = value
                continue
            if np.array_equal(now, value):
                continue
        setattr(obj, name, _copy(value))


def _copy(value: Any) -> Any:
    return value.copy() if isinstance(value, np.ndarray) else copy.deepcopy(value)


def _plain(value: Any) -> bool:
    """Whether ``value`` is plain data (a number, string, None, or a tuple, list or dict of them)."""
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes, np.generic)):
        return True
    if isinstance(value, (tuple, list)):
        return all(_plain(v) or isinstance(v, np.ndarray) for v in value)
    if isinstance(value, dict):
        return all(_plain(k) and (_plain(v) or isinstance(v, np.ndarray)) for k, v in value.items())
    return False


def _slices(spec: Mapping[str, int]) -> dict[str, tuple[slice, int]]:
    out: dict[str, tuple[slice, int]] = {}
    i = 0
    for base, size in spec.items():
        out[base] = (slice(i, i + int(size)), int(size))
        i += int(size)
    return out
