"""The 3-D scene of the slung-load system for Foxglove: cables, hook, platform and load from ``q``.

Like :mod:`slungload.defaults`, this module knows the plant's conventions (issue 2): world z up,
``R1 = Rx(q1) Ry(q2) Rz(q3)``, ``R2 = R1 Rx(q4) Ry(q5)`` (the platform frame),
``R3 = R2 Rx(q6) Ry(q7)``, each link hanging along -z of its own frame.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["SCENE_TOPIC", "SCENE_SCHEMA_NAME", "chain_positions", "scene_update", "SceneChannel", "scene_channels"]

SCENE_TOPIC = "/scene"
SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def chain_positions(q: np.ndarray, lengths: tuple[float, float, float],
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hook, platform and load positions (world, suspension point at the origin) and ``R2``.

    Examples
    --------
    >>> hook, platform, load, R2 = chain_positions(np.zeros(7), (0.75, 0.75, 0.75))
    >>> load.tolist()
    [0.0, 0.0, -2.25]
    """
    L1, L2, L3 = lengths
    down = np.array([0.0, 0.0, -1.0])
    R1 = _rx(q[0]) @ _ry(q[1]) @ _rz(q[2])
    R2 = R1 @ _rx(q[3]) @ _ry(q[4])
    R3 = R2 @ _rx(q[5]) @ _ry(q[6])
    hook = L1 * (R1 @ down)
    platform = hook + L2 * (R2 @ down)
    load = platform + L3 * (R3 @ down)
    return hook, platform, load, R2


def _quaternion(R: np.ndarray) -> dict[str, float]:
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = np.copysign(np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0, R[2, 1] - R[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0, R[0, 2] - R[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0, R[1, 0] - R[0, 1])
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def _pt(p: np.ndarray) -> dict[str, float]:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _pose(p: np.ndarray, R: np.ndarray | None = None) -> dict[str, Any]:
    identity = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    return {"position": _pt(p), "orientation": _quaternion(R) if R is not None else identity}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def scene_update(t: float, q: np.ndarray, lengths: tuple[float, float, float],
                 origin: np.ndarray | None = None) -> dict[str, Any]:
    """A ``foxglove.SceneUpdate`` message (as a dict) drawing the chain at time ``t``."""
    o = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    hook, platform, load, R2 = chain_positions(q, lengths)
    hook, platform, load = hook + o, platform + o, load + o
    sec = int(np.floor(t))
    stamp = {"sec": sec, "nsec": int(round((t - sec) * 1e9))}
    entity = {
        "timestamp": stamp, "frame_id": "world", "id": "slungload", "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False, "metadata": [],
        "lines": [{"type": 0, "pose": _pose(np.zeros(3)), "thickness": 0.01, "scale_invariant": False,
                   "points": [_pt(o), _pt(hook), _pt(platform), _pt(load)], "color": _color(0.2, 0.2, 0.2),
                   "colors": [], "indices": []}],
        "spheres": [{"pose": _pose(hook), "size": _pt(np.full(3, 0.05)), "color": _color(0.9, 0.6, 0.1)},
                    {"pose": _pose(load), "size": _pt(np.full(3, 0.12)), "color": _color(0.8, 0.1, 0.1)}],
        "cubes": [{"pose": _pose(platform, R2), "size": {"x": 0.5, "y": 0.5, "z": 0.08},
                   "color": _color(0.1, 0.4, 0.9, 0.8)}],
        "arrows": [], "cylinders": [], "triangles": [], "texts": [], "models": [],
    }
    return {"deletions": [], "entities": [entity]}


class SceneChannel:
    """Extra MCAP channel for :class:`~cosim.mcaplog.McapLogger`: the scene from ``plant.q``.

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

    @classmethod
    def for_names(cls, names: list[str], parameters: Mapping[str, float]) -> SceneChannel | None:
        """The channel when the record has ``plant.q``; ``None`` otherwise."""
        if not all(f"plant.q[{i}]" in names for i in range(1, 8)):
            return None
        lengths = tuple(float(parameters.get(f"L{i}", 0.75)) for i in (1, 2, 3))
        return cls(names, lengths)  # type: ignore[arg-type]

    def message(self, t: float, signals: np.ndarray) -> bytes:
        return json.dumps(scene_update(t, signals[self.slots], self.lengths)).encode()


def scene_channels(asm: Any) -> list[SceneChannel]:
    """The 3-D scene channel of a run whose system has our plant (lengths from its parameters).

    Declared to the engine under the entry-point group ``slungload.channels`` (``scene``).
    """
    plant = asm.system.blocks.get("plant")
    info = getattr(plant, "info", None)
    if info is None:
        return []
    params = {v.name: float(v.start) for v in info.description.modelVariables
              if v.causality == "parameter" and v.type in ("Real", "Float64") and v.start is not None}
    params.update(getattr(plant, "parameters", {}))
    ch = SceneChannel.for_names(asm.master.names, params)
    return [ch] if ch is not None else []
