"""Signal blocks a scenario can add by name (``system.blocks.<name>.python``): differentiators, gains."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from cosim import errors, plugins
from cosim.blocks import Block, PythonBlock

__all__ = ["SecondDerivative", "Gain", "register_block_type", "make_block", "block_types", "ENTRY_POINT_GROUP"]

BlockFactory = Callable[[str, float, Mapping[str, Any]], Block]
_TYPES: dict[str, BlockFactory] = {}
#: Installed packages declare signal blocks under this entry-point group (``name = "pkg.mod:factory"``).
ENTRY_POINT_GROUP = "slungload.blocks"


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


register_block_type("second_derivative", lambda name, step, o: SecondDerivative(name, step, **o))
register_block_type("gain", lambda name, step, o: Gain(name, step, **o))
