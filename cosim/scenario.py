"""Scenario files: safe YAML loading, schema validation with file, line and key in every problem."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from . import errors
from .scenario_schema import SCENARIO_SCHEMA

__all__ = ["Scenario", "load_scenario", "parse_scenario", "validate_document"]


@dataclass
class Scenario:
    """A validated scenario: the document as loaded, plus where it came from.

    Attributes
    ----------
    data : dict
        The YAML document (plain dicts, lists, numbers and strings).
    path : Path or None
        The file, when loaded from one; relative FMU paths are resolved against its folder.
    lines : dict
        ``key path -> line number`` for error messages raised after validation.
    """

    data: dict[str, Any]
    path: Path | None = None
    lines: dict[tuple[Any, ...], int] = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        return str(self.data["name"])

    @property
    def folder(self) -> Path:
        return self.path.parent if self.path is not None else Path.cwd()

    def where(self, *keys: Any) -> str:
        """``file:line: key 'a.b'`` for messages about ``keys`` (the nearest known line)."""
        f = str(self.path) if self.path is not None else "<scenario>"
        k = tuple(keys)
        while k and k not in self.lines:
            k = k[:-1]
        line = self.lines.get(k, 1)
        return f"{f}:{line}: key '{_dotted(keys)}'" if keys else f"{f}:{line}"

    def get(self, *keys: Any, default: Any = None) -> Any:
        node: Any = self.data
        for k in keys:
            if isinstance(node, dict) and k in node:
                node = node[k]
            elif isinstance(node, list) and isinstance(k, int) and k < len(node):
                node = node[k]
            else:
                return default
        return node


def _dotted(path: Iterable[Any]) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (("." if out else "") + str(p))
    return out or "<top>"


def _line_map(node: yaml.Node, prefix: tuple[Any, ...], out: dict[tuple[Any, ...], int], dups: list[str], fname: str) -> None:
    out.setdefault(prefix, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        seen: set[Any] = set()
        for knode, vnode in node.value:
            key = knode.value
            if key in seen:
                dups.append(f"{fname}:{knode.start_mark.line + 1}: key '{_dotted(prefix + (key,))}': duplicate key")
            seen.add(key)
            out[prefix + (key,)] = knode.start_mark.line + 1
            _line_map(vnode, prefix + (key,), out, dups, fname)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _line_map(item, prefix + (i,), out, dups, fname)


def validate_document(data: Any, lines: dict[tuple[Any, ...], int], fname: str,
                      schema: dict[str, Any] | None = None) -> list[str]:
    """All schema problems of ``data``, each as ``file:line: key 'a.b': what was expected``.

    ``schema`` is the scenario schema unless given (sweep files use their own).
    """
    if not isinstance(data, dict):
        return [f"{fname}:1: the document must be a mapping of keys (name, simulation, ...), got {type(data).__name__}"]
    validator = jsonschema.Draft202012Validator(SCENARIO_SCHEMA if schema is None else schema)
    problems: list[tuple[int, str]] = []

    def line_of(path: tuple[Any, ...]) -> int:
        p = path
        while p and p not in lines:
            p = p[:-1]
        return lines.get(p, 1)

    for err in sorted(validator.iter_errors(data), key=lambda e: list(map(str, e.absolute_path))):
        path = tuple(err.absolute_path)
        if err.validator == "additionalProperties" and isinstance(err.instance, dict):
            allowed = sorted(err.schema.get("properties", {}))
            for key in err.instance:
                if key not in err.schema.get("properties", {}):
                    kp = path + (key,)
                    hint = f" (expected one of: {', '.join(allowed)})" if allowed else ""
                    problems.append((line_of(kp), f"{fname}:{line_of(kp)}: key '{_dotted(kp)}': unknown key{hint}"))
            continue
        if "propertyNames" in err.schema_path:
            kp = path + (err.instance,)
            problems.append((line_of(kp), f"{fname}:{line_of(kp)}: key '{_dotted(kp)}': expected 'block.port' "
                                          f"(for example 'plant.m_load')"))
            continue
        problems.append((line_of(path), f"{fname}:{line_of(path)}: key '{_dotted(path)}': {_explain(err)}"))
    return [p for _, p in sorted(problems)]


def _explain(err: jsonschema.ValidationError) -> str:
    if err.validator == "required":
        return err.message.replace("is a required property", "is required")
    if err.validator == "type":
        return f"expected {err.validator_value}, got {type(err.instance).__name__} {err.instance!r}"
    if err.validator == "enum":
        return f"expected one of {', '.join(map(str, err.validator_value))}, got {err.instance!r}"
    if err.validator == "oneOf" and isinstance(err.instance, dict):
        keys = [s.get("required", [None])[0] for s in err.validator_value if "required" in s]
        if keys:
            return f"give exactly one of: {', '.join(keys)}"
    if err.validator == "anyOf" and isinstance(err.instance, dict):
        keys = [s.get("required", [None])[0] for s in err.validator_value if "required" in s]
        if keys:
            return f"give at least one of: {', '.join(keys)}"
    return err.message


def parse_scenario(text: str, path: str | Path | None = None) -> Scenario:
    """Parse and validate scenario ``text`` (safe YAML only).

    Raises
    ------
    ScenarioError
        With every problem: YAML syntax (with line), duplicate keys, unknown keys, wrong types.

    Examples
    --------
    >>> s = parse_scenario("name: demo\\nsimulation: {duration: 1.0}\\n")
    >>> s.name
    'demo'
    >>> parse_scenario("name: demo\\nsimulation: {duration: -1, speed: 2}\\n", "x.yaml")
    Traceback (most recent call last):
    ...
    cosim.errors.ScenarioError: x.yaml: invalid scenario
      - x.yaml:2: key 'simulation.duration': -1 is less than or equal to the minimum of 0
      - x.yaml:2: key 'simulation.speed': unknown key (expected one of: duration, step, t0)
    """
    fname = str(path) if path is not None else "<scenario>"
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise errors.ScenarioError(f"{fname}{line}: not valid YAML: {problem}") from exc
    lines: dict[tuple[Any, ...], int] = {}
    dups: list[str] = []
    if node is not None:
        _line_map(node, (), lines, dups, fname)
    problems = dups + validate_document(data, lines, fname)
    if problems:
        raise errors.ScenarioError(f"{fname}: invalid scenario", problems)
    return Scenario(data=data, path=Path(path) if path is not None else None, lines=lines)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate the scenario file ``path``.

    Raises
    ------
    ScenarioError
        The file is missing or invalid; every problem is listed.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise errors.ScenarioError(f"{path}: cannot read scenario file: {exc.strerror or exc}") from exc
    return parse_scenario(text, path)
