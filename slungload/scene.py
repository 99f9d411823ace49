"""The 3-D scene of the slung-load system for Foxglove: cables, hook, platform and load from ``q``.

Like :mod:`slungload.defaults`, this module knows the plant's conventions (issue 2): world z up,
``R1 = Rx(q1) Ry(q2) Rz(q3)``, ``R2 = R1 Rx(q4) Ry(q5)`` (the platform frame),
``R3 = R2 Rx(q6) Ry(q7)``, each link hanging along -z of its own frame.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from cosim.run.outputs import json_safe

__all__ = [
    "SCENE_TOPIC",
    "SCENE_SCHEMA_NAME",
    "SCENE_DIGITS",
    "chain_positions",
    "scene_update",
    "SceneChannel",
    "scene_channels",
]

SCENE_TOPIC = "/scene"
#: Significant digits of the scene channel's numbers (a view: 1 nm on a 1 m chain).
SCENE_DIGITS = 9
SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"


# A rotation is kept as its three columns; right-multiplying by an elementary rotation mixes two of them.
_Cols = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def _mix(u: tuple[float, ...], v: tuple[float, ...], c: float, s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``(c u + s v, -s u + c v)``."""
    return (
        (c * u[0] + s * v[0], c * u[1] + s * v[1], c * u[2] + s * v[2]),
        (c * v[0] - s * u[0], c * v[1] - s * u[1], c * v[2] - s * u[2]),
    )


def _times_rx(m: _Cols, a: float) -> _Cols:
    y, z = _mix(m[1], m[2], math.cos(a), math.sin(a))
    return (m[0], y, z)  # type: ignore[return-value]


def _times_ry(m: _Cols, a: float) -> _Cols:
    z, x = _mix(m[2], m[0], math.cos(a), math.sin(a))
    return (x, m[1], z)  # type: ignore[return-value]


def _times_rz(m: _Cols, a: float) -> _Cols:
    x, y = _mix(m[0], m[1], math.cos(a), math.sin(a))
    return (x, y, m[2])  # type: ignore[return-value]


_EYE: _Cols = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _chain(
    q: Any, lengths: tuple[float, float, float]
) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], _Cols]:
    """:func:`chain_positions` in floats (a few microseconds: it runs once per logged instant)."""
    q = [float(x) for x in q]
    R1 = _times_rz(_times_ry(_times_rx(_EYE, q[0]), q[1]), q[2])
    R2 = _times_ry(_times_rx(R1, q[3]), q[4])
    R3 = _times_ry(_times_rx(R2, q[5]), q[6])
    L1, L2, L3 = lengths
    z1, z2, z3 = R1[2], R2[2], R3[2]
    hook = (0.0 - L1 * z1[0], 0.0 - L1 * z1[1], 0.0 - L1 * z1[2])  # L R (0, 0, -1), 0.0 rather than -0.0
    platform = (hook[0] - L2 * z2[0], hook[1] - L2 * z2[1], hook[2] - L2 * z2[2])
    load = (platform[0] - L3 * z3[0], platform[1] - L3 * z3[1], platform[2] - L3 * z3[2])
    return hook, platform, load, R2


def chain_positions(
    q: np.ndarray,
    lengths: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hook, platform and load positions (world, suspension point at the origin) and ``R2``.

    Examples
    --------
    >>> hook, platform, load, R2 = chain_positions(np.zeros(7), (0.75, 0.75, 0.75))
    >>> load.tolist()
    [0.0, 0.0, -2.25]
    """
    hook, platform, load, R2 = _chain(q, lengths)
    return np.array(hook), np.array(platform), np.array(load), np.array(R2).T


def _quat(c: Any) -> dict[str, float]:
    """The unit quaternion of the rotation whose columns are ``c`` (``c[j][i]`` is ``R[i, j]``)."""
    r00, r11, r22 = c[0][0], c[1][1], c[2][2]
    w = math.sqrt(max(0.0, 1.0 + r00 + r11 + r22)) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + r00 - r11 - r22)) / 2.0, c[1][2] - c[2][1])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - r00 + r11 - r22)) / 2.0, c[2][0] - c[0][2])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - r00 - r11 + r22)) / 2.0, c[0][1] - c[1][0])
    return {"x": x, "y": y, "z": z, "w": w}


def _pt(p: np.ndarray) -> dict[str, float]:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def scene_update(
    t: float, q: np.ndarray, lengths: tuple[float, float, float], origin: np.ndarray | None = None
) -> dict[str, Any]:
    """A ``foxglove.SceneUpdate`` message (as a dict) drawing the chain at time ``t``."""
    return _message(_values(t, q, lengths, origin))


def _values(t: float, q: Any, lengths: tuple[float, float, float], origin: Any = None) -> list[Any]:
    """What changes from one scene to the next: the stamp (sec, nsec), the origin, hook, platform and
    load positions, the platform's quaternion (x, y, z, w), in :func:`_message`'s order."""
    o = (0.0, 0.0, 0.0) if origin is None else tuple(float(x) for x in origin)
    hook, platform, load, R2 = _chain(q, lengths)
    sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)  # 0 <= nsec < 1e9 (a foxglove Time), t unchanged
    out: list[Any] = [sec, nsec, *o]
    for p in (hook, platform, load):
        out.extend(x + y for x, y in zip(p, o))
    return out + list(_quat(R2).values())


def _message(v: Any) -> dict[str, Any]:
    """The scene message of :func:`_values`' ``v`` (numbers, or the markers of a template)."""
    o, hook, platform, load = (dict(zip("xyz", v[i : i + 3])) for i in (2, 5, 8, 11))
    pose = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    entity = {
        "timestamp": {"sec": v[0], "nsec": v[1]},
        "frame_id": "world",
        "id": "slungload",
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
        "lines": [
            {
                "type": 0,
                "pose": pose,
                "thickness": 0.01,
                "scale_invariant": False,
                "points": [o, hook, platform, load],
                "color": _color(0.2, 0.2, 0.2),
                "colors": [],
                "indices": [],
            }
        ],
        "spheres": [
            {"pose": {**pose, "position": hook}, "size": _pt(np.full(3, 0.05)), "color": _color(0.9, 0.6, 0.1)},
            {"pose": {**pose, "position": load}, "size": _pt(np.full(3, 0.12)), "color": _color(0.8, 0.1, 0.1)},
        ],
        "cubes": [
            {
                "pose": {"position": platform, "orientation": dict(zip("xyzw", v[14:18]))},
                "size": {"x": 0.5, "y": 0.5, "z": 0.08},
                "color": _color(0.1, 0.4, 0.9, 0.8),
            }
        ],
        "arrows": [],
        "cylinders": [],
        "triangles": [],
        "texts": [],
        "models": [],
    }
    return {"deletions": [], "entities": [entity]}


class SceneChannel:
    """Extra MCAP channel for :class:`~cosim.observe.mcaplog.McapLogger`: the scene from ``plant.q``.

    Parameters
    ----------
    names : list of str
        The master's signal names; the scene needs ``plant.q[1]..q[7]``.
    lengths : tuple of float
        Cable lengths ``L1, L2, L3`` (m).
    """

    topic = SCENE_TOPIC
    schema_name = SCENE_SCHEMA_NAME
    schema = {"type": "object", "title": SCENE_SCHEMA_NAME}

    def __init__(self, names: list[str], lengths: tuple[float, float, float]) -> None:
        index = {n: i for i, n in enumerate(names)}
        self.slots = np.array([index[f"plant.q[{i}]"] for i in range(1, 8)], dtype=np.intp)
        self.lengths = lengths
        # the message as text with a slot per number: the stamp's integers, then floats to
        # SCENE_DIGITS significant digits (a repr of each would cost 4 times as much)
        text = json.dumps(_message([f"@@{i}@@" for i in range(18)])).replace("%", "%%")
        self._order = [int(i) for i in re.findall(r'"@@(\d+)@@"', text)]
        self._template = re.sub(r'"@@(\d+)@@"', lambda m: "%d" if int(m.group(1)) < 2 else f"%.{SCENE_DIGITS}g", text)

    @classmethod
    def for_names(cls, names: list[str], parameters: Mapping[str, float]) -> SceneChannel | None:
        """The channel when the record has ``plant.q``; ``None`` otherwise."""
        if not all(f"plant.q[{i}]" in names for i in range(1, 8)):
            return None
        lengths = tuple(float(parameters.get(f"L{i}", 0.75)) for i in (1, 2, 3))
        return cls(names, lengths)  # type: ignore[arg-type]

    def message(self, t: float, signals: np.ndarray) -> bytes:
        """The scene at ``t`` as JSON: :func:`scene_update`'s message, its positions and quaternion to
        :data:`SCENE_DIGITS` significant digits (the exact state is logged on ``/plant``); a number
        that is not finite is ``null`` (:func:`cosim.run.outputs.json_safe`)."""
        v = _values(t, signals[self.slots].tolist(), self.lengths)
        if not all(map(math.isfinite, v[2:])):  # the project's JSON rule: not finite is null (strict JSON)
            return json.dumps(json_safe(_message(v)), allow_nan=False).encode()
        return (self._template % tuple([v[i] for i in self._order])).encode()


def scene_channels(asm: Any) -> list[SceneChannel]:
    """The 3-D scene channel of a run whose system has our plant (lengths from its parameters).

    Declared to the engine under the entry-point group ``cosim.channels`` (``scene``).
    """
    plant = asm.system.blocks.get("plant")
    info = getattr(plant, "info", None)
    if info is None:
        return []
    params = {
        v.name: float(v.start)
        for v in info.description.modelVariables
        if v.causality == "parameter" and v.type in ("Real", "Float64") and v.start is not None
    }
    params.update(getattr(plant, "parameters", {}))
    ch = SceneChannel.for_names(asm.master.names, params)
    return [ch] if ch is not None else []
