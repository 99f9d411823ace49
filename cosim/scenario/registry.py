"""The controller registry: scenario names to factories of controller blocks (laws plug in here)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any, Protocol

from cosim import errors, plugins
from cosim.blocks import Block

__all__ = [
    "ControllerFactory",
    "register_controller",
    "make_controller",
    "controller_names",
    "is_code_reference",
    "ENTRY_POINT_GROUP",
    "CodeNotAllowedError",
]

#: Installed packages may declare controllers under this entry-point group (``name = "pkg.mod:factory"``).
ENTRY_POINT_GROUP = "cosim.controllers"


class ControllerFactory(Protocol):
    """Builds the controller block of a scenario.

    Parameters
    ----------
    name : str
        Block name to give it (``"controller"``).
    step : float
        Its communication step in seconds.
    gains : mapping
        The scenario's ``controller.gains`` as written (opaque to cosim).
    nominal : mapping
        The scenario's ``controller.nominal`` (nominal model parameters; opaque to cosim).

    Returns
    -------
    Block
        Usually a :class:`~cosim.blocks.PythonBlock`; its port names are wired by name.
    """

    def __call__(self, name: str, step: float, gains: Mapping[str, Any], nominal: Mapping[str, Any]) -> Block: ...


_REGISTRY: dict[str, ControllerFactory] = {}


class CodeNotAllowedError(errors.ScenarioError):
    """A scenario names Python code to import (``module:factory``) and loading code was not allowed."""


def is_code_reference(name: str) -> bool:
    """Whether ``name`` is the ``package.module:factory`` form (code to import), not a registered name.

    Examples
    --------
    >>> is_code_reference("composite"), is_code_reference("mypkg.ctrl:make")
    (False, True)
    """
    return ":" in name and name not in _REGISTRY


def register_controller(name: str, factory: ControllerFactory | None = None) -> Any:
    """Register ``factory`` under ``name``; usable as a decorator.

    Examples
    --------
    >>> from cosim.blocks import FunctionBlock
    >>> @register_controller("doc-zero")
    ... def zero(name, step, gains, nominal):
    ...     return FunctionBlock(name, step, {}, {"u": 1}, lambda t, u: {"u": 0.0})
    >>> make_controller("doc-zero", step=0.01).outputs
    ['u']
    """

    def deco(f: ControllerFactory) -> ControllerFactory:
        _REGISTRY[name] = f
        return f

    return deco(factory) if factory is not None else deco


def _lookup(name: str, allow_code: bool) -> ControllerFactory | None:
    if name in _REGISTRY:
        return _REGISTRY[name]
    declared = plugins.load_one(ENTRY_POINT_GROUP, name)
    if declared is not None:
        return declared
    if ":" in name:
        if not allow_code:
            raise CodeNotAllowedError(
                f"controller '{name}' names Python code to import; a scenario loads code only when "
                "allowed (slungload run --allow-code, or SLUNGLOAD_ALLOW_CODE=1); an installed package "
                f"can instead declare it under the entry-point group '{ENTRY_POINT_GROUP}'"
            )
        module, _, attr = name.partition(":")
        try:
            obj: Callable[..., Block] = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError):
            return None
        return obj
    return None


def controller_names() -> list[str]:
    """Names registered here or declared by installed packages."""
    names = set(_REGISTRY)
    names.update(plugins.entry_points(ENTRY_POINT_GROUP))
    return sorted(names)


def make_controller(
    name: str,
    step: float,
    gains: Mapping[str, Any] | None = None,
    nominal: Mapping[str, Any] | None = None,
    block_name: str = "controller",
    allow_code: bool = False,
) -> Block:
    """Build the controller block ``name``: registered here, declared by an installed package
    (entry points), or, only with ``allow_code``, ``"package.module:factory"`` imported.

    Raises
    ------
    CodeNotAllowedError
        ``name`` is ``module:factory`` and ``allow_code`` is false (nothing is imported).
    ScenarioError
        No such controller, or its factory refused the gains.
    """
    factory = _lookup(name, allow_code)
    if factory is None:
        raise errors.ScenarioError(
            f"unknown controller '{name}' (known: {', '.join(controller_names()) or 'none'}; "
            "or give 'package.module:factory' with --allow-code)"
        )
    try:
        block = factory(block_name, step, dict(gains or {}), dict(nominal or {}))
    except errors.CosimError:
        raise
    except (TypeError, ValueError, KeyError) as exc:
        raise errors.ScenarioError(f"controller '{name}': {type(exc).__name__}: {exc}") from exc
    if not isinstance(block, Block):
        raise errors.ScenarioError(f"controller '{name}': factory returned {type(block).__name__}, not a Block")
    return block
