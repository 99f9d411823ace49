"""Signal blocks a scenario can add by name (``system.blocks.<name>.python``): differentiators, gains."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from . import errors
from .blocks import Block, PythonBlock

__all__ = ["SecondDerivative", "Gain", "Shuttle", "register_block_type", "make_block", "block_types"]

BlockFactory = Callable[[str, float, Mapping[str, Any]], Block]
_TYPES: dict[str, BlockFactory] = {}


def register_block_type(name: str, factory: BlockFactory) -> None:
    """Make ``factory(name, step, options) -> Block`` available to scenarios as ``python: name``."""
    _TYPES[name] = factory


def block_types() -> list[str]:
    """Names usable as ``python:`` in a scenario's block."""
    return sorted(_TYPES)


def make_block(kind: str, name: str, step: float, options: Mapping[str, Any] | None = None) -> Block:
    """Build the signal block ``kind``; options are checked by its factory.

    Raises
    ------
    ScenarioError
        Unknown kind, or options the block refuses.
    """
    if kind not in _TYPES:
        raise errors.ScenarioError(f"unknown python block '{kind}' (known: {', '.join(block_types())})")
    try:
        return _TYPES[kind](name, step, dict(options or {}))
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


class Shuttle(PythonBlock):
    """A point shuttling back and forth along ``direction`` with a trapezoidal velocity profile.

    From rest at the origin it accelerates at ``a_max`` to ``v_max``, cruises, brakes to rest at
    ``distance``, dwells ``dwell`` seconds, and comes back the same way, ``cycles`` times (an
    operator driving a crane between two places as fast as it goes).  Outputs the position
    ``x``, velocity ``v`` and acceleration ``a`` (3-vectors); the motion starts at ``start``.
    Between block steps the acceleration is the one at the step's start (zero-order hold).

    Examples
    --------
    >>> b = Shuttle("s", 0.01, distance=2.0, v_max=1.0, a_max=0.5)
    >>> round(b.profile(2.0)[0], 6), round(b.profile(4.0)[0], 6)    # end of ramp, cruising
    (1.0, 2.0)
    """

    output_ports = {"x": 3, "v": 3, "a": 3}

    def __init__(self, name: str, step_size: float, distance: float, v_max: float, a_max: float,
                 dwell: float = 0.0, cycles: int = 1, start: float = 0.0,
                 direction=(1.0, 0.0, 0.0)) -> None:
        super().__init__(name, step_size)
        if not (distance > 0 and v_max > 0 and a_max > 0 and dwell >= 0 and cycles >= 1):
            raise ValueError("shuttle needs distance, v_max, a_max > 0, dwell >= 0, cycles >= 1")
        d = np.asarray(direction, dtype=float)
        if d.shape != (3,) or not np.linalg.norm(d) > 0:
            raise ValueError(f"direction must be a non-zero 3-vector, got {direction!r}")
        self.dir = d / np.linalg.norm(d)
        self.distance, self.v_max, self.a_max = float(distance), float(v_max), float(a_max)
        self.dwell, self.cycles, self.start = float(dwell), int(cycles), float(start)
        t_ramp = self.v_max / self.a_max
        if self.a_max * t_ramp**2 > self.distance:      # never reaches v_max: triangular
            t_ramp = (self.distance / self.a_max) ** 0.5
            self.v_max = self.a_max * t_ramp
        self.t_ramp = t_ramp
        self.t_cruise = (self.distance - self.a_max * t_ramp**2) / self.v_max
        self.t_move = 2.0 * t_ramp + self.t_cruise

    def _leg(self, tau: float):
        """(s, v, a) along one leg of length ``distance`` at time ``tau`` into it."""
        a, tr, tc = self.a_max, self.t_ramp, self.t_cruise
        if tau <= 0.0:
            return 0.0, 0.0, 0.0
        if tau < tr:
            return 0.5 * a * tau**2, a * tau, a
        if tau < tr + tc:
            return 0.5 * a * tr**2 + self.v_max * (tau - tr), self.v_max, 0.0
        if tau < self.t_move:
            r = self.t_move - tau
            return self.distance - 0.5 * a * r**2, a * r, -a
        return self.distance, 0.0, 0.0

    def profile(self, t: float):
        """(s, v, a) along the direction at time ``t``."""
        tau = t - self.start
        period = 2.0 * (self.t_move + self.dwell)
        if tau <= 0.0 or tau >= self.cycles * period:
            return (0.0, 0.0, 0.0)
        tau = tau % period
        half = self.t_move + self.dwell
        if tau < half:
            return self._leg(tau)
        s, v, a = self._leg(tau - half)
        return self.distance - s, -v, -a

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        s, v, a = self.profile(t)
        return {"x": s * self.dir, "v": v * self.dir, "a": a * self.dir}


register_block_type("shuttle", lambda name, step, o: Shuttle(name, step, **o))
register_block_type("second_derivative", lambda name, step, o: SecondDerivative(name, step, **o))
register_block_type("gain", lambda name, step, o: Gain(name, step, **o))
