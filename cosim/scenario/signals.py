"""Signal blocks a scenario adds by name (``system.blocks.<name>.python``): derivatives, integrators, filters, gains."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from cosim import errors, plugins
from cosim.blocks import Block, PythonBlock

__all__ = [
    "SecondDerivative",
    "Derivative",
    "Integrator",
    "LowPass",
    "Gain",
    "register_block_type",
    "make_block",
    "block_types",
    "ENTRY_POINT_GROUP",
]

BlockFactory = Callable[[str, float, Mapping[str, Any]], Block]
_TYPES: dict[str, BlockFactory] = {}
#: Installed packages declare signal blocks under this entry-point group (``name = "pkg.mod:factory"``).
ENTRY_POINT_GROUP = "cosim.blocks"


def register_block_type(name: str, factory: BlockFactory) -> None:
    """Make ``factory(name, step, options) -> Block`` available to scenarios as ``python: name``."""
    _TYPES[name] = factory


def _factory(kind: str) -> BlockFactory | None:
    return _TYPES.get(kind) or plugins.load_one(ENTRY_POINT_GROUP, kind)


def block_types() -> list[str]:
    """Names usable as ``python:`` in a scenario's block (registered here or declared by packages)."""
    return sorted(set(_TYPES) | set(plugins.entry_points(ENTRY_POINT_GROUP)))


def make_block(kind: str, name: str, step: float, options: Mapping[str, Any] | None = None) -> Block:
    """Build the signal block ``kind``; options are checked by its factory.

    Raises
    ------
    ScenarioError
        Unknown kind, or options the block refuses.
    """
    factory = _factory(kind)
    if factory is None:
        raise errors.ScenarioError(f"unknown python block '{kind}' (known: {', '.join(block_types())})")
    try:
        return factory(name, step, dict(options or {}))
    except (TypeError, ValueError, KeyError) as exc:
        raise errors.ScenarioError(f"python block '{kind}': {type(exc).__name__}: {exc}") from exc


class SecondDerivative(PythonBlock):
    """``d2x = (x_k - 2 x_{k-1} + x_{k-2}) / H^2`` at the block's own step ``H`` (0 until 3 samples).

    Turns a position (a crane's boom tip) into an acceleration (the plant's ``a_suspension``).
    The backward difference lags the true acceleration by one step ``H``.

    Examples
    --------
    >>> b = SecondDerivative("d", 0.1, size=1)
    >>> b.bind(np.zeros(1), np.zeros(1))
    >>> for k in range(4):
    ...     b.u[0] = 0.5 * (0.1 * k) ** 2
    ...     b.exchange(0.1 * k)
    >>> round(float(b.y[0]), 9)
    1.0
    """

    def __init__(self, name: str, step_size: float, size: int = 1) -> None:
        self.input_ports = {"x": int(size)}
        self.output_ports = {"d2x": int(size)}
        super().__init__(name, step_size)
        self._hist = np.zeros((2, int(size)))
        self._n = 0
        self._scale = 1.0 / step_size**2

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        x = np.atleast_1d(np.asarray(inputs["x"], dtype=float))
        out = (x - 2.0 * self._hist[1] + self._hist[0]) * self._scale if self._n >= 2 else np.zeros_like(x)
        self._hist[0] = self._hist[1]
        self._hist[1] = x
        self._n += 1
        return {"d2x": out}


class Gain(PythonBlock):
    """``y = gain * u + offset`` elementwise (unit conversions between blocks)."""

    def __init__(self, name: str, step_size: float, size: int = 1, gain: float = 1.0, offset: float = 0.0) -> None:
        self.input_ports = {"u": int(size)}
        self.output_ports = {"y": int(size)}
        super().__init__(name, step_size)
        self.gain, self.offset = float(gain), float(offset)

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        return {"y": self.gain * np.asarray(inputs["u"]) + self.offset}


class _Sampled(PythonBlock):
    """``u`` in, ``y`` out, ``size`` elements, updated once per block step ``H`` (the common part)."""

    def __init__(self, name: str, step_size: float, size: int = 1) -> None:
        if int(size) < 1:
            raise ValueError(f"size must be >= 1, got {size!r}")
        self.input_ports = {"u": int(size)}
        self.output_ports = {"y": int(size)}
        super().__init__(name, step_size)
        self._prev: np.ndarray | None = None  # u at the previous step
        self._y = np.zeros(int(size))


def _time_constant(tau: float) -> float:
    tau = float(tau)
    if not (tau >= 0.0 and np.isfinite(tau)):
        raise ValueError(f"tau must be a finite number >= 0 (s), got {tau!r}")
    return tau


class Derivative(_Sampled):
    """First derivative through a first-order filter: ``D(s) = s / (tau s + 1)``.

    ``y_k = a y_{k-1} + (1 - a) (u_k - u_{k-1}) / H`` with ``a = exp(-H / tau)`` (``a = 0`` for
    ``tau = 0``: the backward difference), ``y_0 = 0``: the exact response of the filter to the
    backward difference held over each step, so a ramp ``u = c t`` gives ``y -> c`` exactly once the
    transient ``a^k`` has died out (at once for ``tau = 0``). Discrete transfer function
    ``(1 - a)(1 - z^-1) / (H (1 - a z^-1))``. Turns a velocity into an acceleration (a crane's tip
    velocity into the plant's ``a_suspension``); ``tau`` filters the noise the difference amplifies.

    Examples
    --------
    >>> b = Derivative("d", 0.1, tau=0.0)
    >>> b.bind(np.zeros(1), np.zeros(1))
    >>> for k in range(3):
    ...     b.u[0] = 2.0 * (0.1 * k)
    ...     b.exchange(0.1 * k)
    >>> round(float(b.y[0]), 12)
    2.0
    """

    def __init__(self, name: str, step_size: float, size: int = 1, tau: float = 0.0) -> None:
        super().__init__(name, step_size, size)
        self.tau = _time_constant(tau)
        self._a = float(np.exp(-step_size / self.tau)) if self.tau > 0 else 0.0
        self._g = (1.0 - self._a) / step_size

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        u = np.array(np.atleast_1d(inputs["u"]), dtype=float)
        if self._prev is not None:
            self._y = self._a * self._y + self._g * (u - self._prev)
        self._prev = u
        return {"y": self._y}


class Integrator(_Sampled):
    """``y = initial + int u dt``, by the trapezoid rule (``method: trapezoid``, the default) or
    forward Euler (``method: euler``) at the block's step ``H``.

    Trapezoid: ``y_k = y_{k-1} + H (u_k + u_{k-1}) / 2``, exact for an input linear between the
    steps (a velocity into a position), transfer function ``(H/2)(1 + z^-1) / (1 - z^-1)``.
    Euler: ``y_k = y_{k-1} + H u_{k-1}``, exact for an input held over each step (the master's
    zero-order hold), ``H z^-1 / (1 - z^-1)``. ``y_0 = initial`` (a number, or one per element).

    Examples
    --------
    >>> b = Integrator("i", 0.5, initial=1.0)
    >>> b.bind(np.zeros(1), np.zeros(1))
    >>> for k in range(3):
    ...     b.u[0] = 0.5 * k
    ...     b.exchange(0.5 * k)
    >>> float(b.y[0])                                # 1 + int_0^1 t dt
    1.5
    """

    def __init__(
        self, name: str, step_size: float, size: int = 1, method: str = "trapezoid", initial: Any = 0.0
    ) -> None:
        super().__init__(name, step_size, size)
        if method not in ("trapezoid", "euler"):
            raise ValueError(f"method must be 'trapezoid' or 'euler', got {method!r}")
        self.method = method
        self._y = np.array(np.broadcast_to(np.asarray(initial, dtype=float), (int(size),)))
        self._h = float(step_size)

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        u = np.array(np.atleast_1d(inputs["u"]), dtype=float)
        if self._prev is not None:
            self._y = self._y + (
                self._h * 0.5 * (u + self._prev) if self.method == "trapezoid" else self._h * self._prev
            )
        self._prev = u
        return {"y": self._y}


class LowPass(_Sampled):
    """First-order low-pass ``1 / (tau s + 1)``, discretized exactly for the input held over each
    step (zero-order hold, the master's): ``y_k = a y_{k-1} + (1 - a) u_{k-1}``, ``a = exp(-H / tau)``.

    The output at ``t_k`` is the filter's exact state there, so it lags the input by the step;
    transfer function ``(1 - a) z^-1 / (1 - a z^-1)``. ``y_0 = initial`` when given, else the first
    input (the filter starts at rest on it). ``tau = 0`` passes the previous input on.

    Examples
    --------
    >>> b = LowPass("f", 0.1, tau=0.1)
    >>> b.bind(np.zeros(1), np.zeros(1))
    >>> for k in range(3):
    ...     b.u[0] = 1.0 if k else 0.0
    ...     b.exchange(0.1 * k)
    >>> round(float(b.y[0]), 12) == round(1.0 - float(np.exp(-1.0)), 12)
    True
    """

    def __init__(self, name: str, step_size: float, size: int = 1, tau: float = 1.0, initial: Any = None) -> None:
        super().__init__(name, step_size, size)
        self.tau = _time_constant(tau)
        self._a = float(np.exp(-step_size / self.tau)) if self.tau > 0 else 0.0
        self._initial = None if initial is None else np.broadcast_to(np.asarray(initial, dtype=float), (int(size),))

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        u = np.array(np.atleast_1d(inputs["u"]), dtype=float)
        if self._prev is None:
            self._y = np.array(self._initial if self._initial is not None else u, dtype=float)
        else:
            self._y = self._a * self._y + (1.0 - self._a) * self._prev
        self._prev = u
        return {"y": self._y}


register_block_type("derivative", lambda name, step, o: Derivative(name, step, **o))
register_block_type("integrator", lambda name, step, o: Integrator(name, step, **o))
register_block_type("lowpass", lambda name, step, o: LowPass(name, step, **o))
register_block_type("second_derivative", lambda name, step, o: SecondDerivative(name, step, **o))
register_block_type("gain", lambda name, step, o: Gain(name, step, **o))
