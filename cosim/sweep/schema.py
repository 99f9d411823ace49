"""The JSON schema of sweep files (draft 2020-12); every object rejects unknown keys."""

from __future__ import annotations

from typing import Any

from cosim.scenario.schema import object_schema

__all__ = ["SWEEP_SCHEMA"]

_NUM = {"type": "number"}
_KEY = {
    "type": "string",
    "minLength": 1,
    "pattern": r"^\S+$",
    "description": "a scenario key: 'block.port' (a parameter), 'seed', 'initial_state.q[3]', "
    "'controller.gains.K_ps', 'parameters.plant.m_load', ...",
}


_SPACE = object_schema(
    {"start": _NUM, "stop": _NUM, "num": {"type": "integer", "minimum": 1}}, ("start", "stop", "num")
)
_POS_SPACE = object_schema(
    {
        "start": {"type": "number", "exclusiveMinimum": 0},
        "stop": {"type": "number", "exclusiveMinimum": 0},
        "num": {"type": "integer", "minimum": 1},
    },
    ("start", "stop", "num"),
)
_RANGE = object_schema(
    {"start": {"type": "integer"}, "stop": {"type": "integer"}, "step": {"type": "integer", "minimum": 1}},
    ("start", "stop"),
)
_KINDS = ("values", "linspace", "logspace", "range")

_AXIS = object_schema(
    {
        "key": _KEY,
        "name": {"type": "string", "minLength": 1, "description": "column name (default: the key)"},
        "values": {"type": "array", "minItems": 1},
        "linspace": _SPACE,
        "logspace": _POS_SPACE,
        "range": _RANGE,
    },
    ("key",),
    oneOf=[{"required": [k]} for k in _KINDS],
)

# if/then/else rather than oneOf, so a bad axis reports its own problems (an unknown key, a
# missing 'num') instead of "give exactly one of: key, zip"
_DIMENSION = {
    "if": {"type": "object", "required": ["zip"]},
    "then": object_schema({"zip": {"type": "array", "items": _AXIS, "minItems": 1}}, ("zip",)),
    "else": _AXIS,
}

_PAIR = {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2}
_POS_PAIR = {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 2, "maxItems": 2}
_DISTS = ("uniform", "normal", "loguniform")
_RANDOM_AXIS = object_schema(
    {
        "key": _KEY,
        "name": {"type": "string", "minLength": 1},
        "uniform": {**_PAIR, "description": "[low, high]"},
        "normal": {**_PAIR, "description": "[mean, standard deviation]"},
        "loguniform": {**_POS_PAIR, "description": "[low, high], both > 0"},
        "size": {"type": "integer", "minimum": 1, "description": "draw a vector of this length"},
    },
    ("key",),
    oneOf=[{"required": [k]} for k in _DISTS],
)

SWEEP_SCHEMA: dict[str, Any] = object_schema(
    {
        "name": {"type": "string", "minLength": 1},
        "description": {"type": "string"},
        "base": {
            "type": "string",
            "minLength": 1,
            "description": "'default' (the built-in scenario) or a scenario file relative to the sweep file",
        },
        "set": {
            "type": "object",
            "propertyNames": _KEY,
            "description": "scenario keys set in every run (same keys as the axes)",
        },
        "grid": {
            "type": "array",
            "items": _DIMENSION,
            "minItems": 1,
            "description": "dimensions crossed as a full grid; a 'zip' dimension advances its axes together",
        },
        "random": object_schema(
            {
                "samples": {"type": "integer", "minimum": 1},
                "seed": {"type": "integer", "minimum": 0},
                "axes": {"type": "array", "items": _RANDOM_AXIS, "minItems": 1},
            },
            ("samples", "seed", "axes"),
        ),
        "bisect": object_schema(
            {
                "key": _KEY,
                "name": {"type": "string", "minLength": 1},
                "low": _NUM,
                "high": _NUM,
                "tol": {"type": "number", "exclusiveMinimum": 0},
                "max_runs": {"type": "integer", "minimum": 2},
                "linear": {
                    "type": "boolean",
                    "description": "also the linear analysis' limit (plant parameters: eigenvalues at rest)",
                },
            },
            ("key", "low", "high", "tol"),
            description="the largest value of 'key' in [low, high] whose run is stable, to 'tol'",
        ),
        "keep_logs": {"enum": ["failed", "all", "none"]},
        "case_timeout_s": {
            "type": "number",
            "exclusiveMinimum": 0,
            "description": "seconds one case may run on a local worker; past it: status timeout, the worker replaced",
        },
        "plots": object_schema(
            {
                "map": object_schema(
                    {"x": {"type": "string"}, "y": {"type": "string"}, "color": {"type": "string"}}, ("x", "y")
                ),
                "kpis": {"type": "array", "items": {"type": "string"}},
            }
        ),
    },
    ("name",),
    anyOf=[{"required": [k]} for k in ("grid", "random", "bisect")],
)
