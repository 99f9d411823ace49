"""FMI units: definitions read from a modelDescription and the conversions between them.

An FMI unit is a name with base-unit exponents (kg, m, s, A, K, mol, cd, rad), a ``factor`` and
an ``offset``: ``value_SI = factor * value + offset``. Two units convert into each other when their
exponents are equal; the conversion is the linear map through SI. :mod:`cosim.fmi.ports` plans them
once at set-up, for the ports of a system.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

__all__ = [
    "BASE_UNITS",
    "Unit",
    "unit_table",
    "variable_unit",
    "variable_units",
    "linear_map",
    "describe_unit",
    "format_number",
    "same_unit",
]

#: The FMI base units, in the order of the ``BaseUnit`` attributes.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """One FMI unit: ``value_SI = factor * value + offset`` in the base units ``exponents``.

    ``defined`` is false for a unit name that the FMU uses without a ``UnitDefinitions`` entry
    (or an entry without ``BaseUnit``): it converts into nothing but itself. ``relative`` marks a
    ``relativeQuantity`` (a temperature difference): its offset is ignored.

    Examples
    --------
    >>> degC = Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)
    >>> degC.to_si(20.0)
    293.15
    """

    name: str
    exponents: tuple[int, ...] = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0
    defined: bool = True
    relative: bool = False

    def to_si(self, value: float) -> float:
        return self.factor * value + (0.0 if self.relative else self.offset)

    def base(self) -> str:
        """The SI base units as text, ``kg.m.s-2`` for a newton, ``1`` for a pure number."""
        parts = [b if e == 1 else f"{b}{e}" for b, e in zip(BASE_UNITS, self.exponents) if e]
        return ".".join(parts) or "1"


def _unit_from_definition(u: Any) -> Unit:
    b = u.baseUnit
    if b is None:
        return Unit(str(u.name), defined=False)
    return Unit(str(u.name), tuple(int(getattr(b, k)) for k in BASE_UNITS), float(b.factor), float(b.offset))


def unit_table(md: Any) -> dict[str, Unit]:
    """Every unit of a modelDescription's ``UnitDefinitions``, by name (FMI 2.0 and 3.0)."""
    return {str(u.name): _unit_from_definition(u) for u in getattr(md, "unitDefinitions", None) or ()}


def variable_unit(var: Any, table: Mapping[str, Unit]) -> Unit | None:
    """The unit of a variable (its own ``unit`` or its declared type's), or None when it has none."""
    dt = getattr(var, "declaredType", None)
    name = getattr(var, "unit", None) or (getattr(dt, "unit", None) if dt is not None else None)
    if not name:
        return None
    rel = getattr(var, "relativeQuantity", None)
    if rel is None and dt is not None:
        rel = getattr(dt, "relativeQuantity", False)
    unit = table.get(name, Unit(name, defined=False))
    return replace(unit, relative=True) if rel else unit


def variable_units(md: Any) -> dict[str, Unit]:
    """``{variable name: Unit}`` for every variable of ``md`` that declares a unit."""
    table = unit_table(md)
    out = {}
    for v in md.modelVariables:
        u = variable_unit(v, table)
        if u is not None:
            out[v.name] = u
    return out


def same_unit(a: Unit, b: Unit) -> bool:
    if a.relative != b.relative and (a.offset or b.offset):
        return False  # the offset counts on one side only: linear_map refuses them
    if a.name == b.name:
        return True
    return a.defined and b.defined and (a.exponents, a.factor, a.offset) == (b.exponents, b.factor, b.offset)


def linear_map(src: Unit, dst: Unit) -> tuple[float, float]:
    """``(factor, offset)`` with ``value_dst = factor * value_src + offset``.

    Two relative quantities (``relativeQuantity``, differences) convert without their offsets. A
    relative quantity and an absolute one convert only when neither unit has an offset (rad and a
    relative rad); with an offset (a degC temperature into a K difference) there is no right
    answer, and they are refused.

    Raises
    ------
    ValueError
        The units do not convert (different base exponents, a unit without definition, or a
        relative and an absolute quantity with an offset); the message names both units.

    Examples
    --------
    >>> deg = Unit("deg", (0, 0, 0, 0, 0, 0, 0, 1), 0.017453292519943295)
    >>> linear_map(deg, Unit("rad", (0, 0, 0, 0, 0, 0, 0, 1)))
    (0.017453292519943295, 0.0)
    >>> kelvin = (0,) * 4 + (1, 0, 0, 0)
    >>> degC, degF = Unit("degC", kelvin, 1.0, 273.15), Unit("degF", kelvin, 5 / 9, 255.3722222222222)
    >>> f, o = linear_map(degC, degF); round(f * 100.0 + o, 9)
    212.0
    """
    if same_unit(src, dst):
        return 1.0, 0.0
    if not (src.defined and dst.defined):
        missing = " and ".join(f"'{u.name}'" for u in (src, dst) if not u.defined)
        raise ValueError(
            f"'{src.name}' and '{dst.name}' cannot be converted: {missing} has no definition "
            "(UnitDefinitions/Unit with a BaseUnit)"
        )
    bad = [u.name for u in (src, dst) if not (math.isfinite(u.factor) and u.factor != 0.0 and math.isfinite(u.offset))]
    if bad:
        raise ValueError(f"'{bad[0]}' has a factor that is 0 or not finite, or an offset that is not finite")
    if src.exponents != dst.exponents:
        raise ValueError(f"'{src.name}' ({src.base()}) and '{dst.name}' ({dst.base()}) are incompatible units")
    if src.relative != dst.relative and (src.offset or dst.offset):
        rel, ab = (src, dst) if src.relative else (dst, src)
        raise ValueError(
            f"'{rel.name}' is a relativeQuantity (a difference, its offset ignored) and '{ab.name}' an "
            "absolute quantity, and an offset makes them differ: declare both relative or both absolute, "
            "or give the scale and offset by hand"
        )
    relative = src.relative and dst.relative
    so, do = (0.0, 0.0) if relative else (src.offset, dst.offset)
    if dst.factor == 1.0 and do == 0.0:
        return src.factor, so
    return src.factor / dst.factor, (so - do) / dst.factor


def format_number(x: float) -> str:
    return str(int(x)) if math.isfinite(x) and x == int(x) and abs(x) < 1e16 else repr(float(x))


def describe_unit(unit: Unit | None) -> str:
    """The SI conversion of ``unit`` as text (``0.017453292519943295*x rad``, ``x + 273.15 K``).

    Examples
    --------
    >>> describe_unit(Unit("kN", (1, 1, -2, 0, 0, 0, 0, 0), 1000.0))
    '1000*x kg.m.s-2'
    >>> describe_unit(Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15))
    'x + 273.15 K'
    """
    if unit is None:
        return ""
    if not unit.defined:
        return "(no definition)"
    term = "x" if unit.factor == 1.0 else f"{format_number(unit.factor)}*x"
    if unit.offset and not unit.relative:
        term += f" {'+' if unit.offset > 0 else '-'} {format_number(abs(unit.offset))}"
    return f"{term} {unit.base()}" + (" (relative)" if unit.relative else "")
