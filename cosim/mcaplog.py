"""MCAP logging of a run: one JSON channel per block with named fields, finalized even on failure."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.reader import make_reader
from mcap.writer import Writer

from .blocks import split_index

__all__ = ["McapLogger", "read_mcap", "STATUS_TOPIC", "LOG_TOPIC"]

#: Topic of the run's final status message (``{"status": ..., "error": ...}``).
STATUS_TOPIC = "/cosim/status"
#: Topic of the set-up log (``foxglove.Log`` messages at the start time: unit conversions).
LOG_TOPIC = "/cosim/log"
_LOG_SCHEMA = {"type": "object", "title": "foxglove.Log", "properties": {
    "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
    "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
    "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"},
    "line": {"type": "integer"}}}


class McapLogger:
    """Master listener that writes the signals of each block to ``path`` as MCAP.

    Each block is a channel ``/<block>`` whose JSON messages hold ``t`` and one field per port:
    a number for a scalar port, an array for an array port (``q`` for ``q[1]..q[n]``, so Foxglove
    plots ``/plant.q[5]`` for the 1-based ``q[6]``). Log time is the simulated time in
    nanoseconds. :meth:`close` writes a status message (``ok``, ``error`` with its message, or
    ``interrupted``) and finalizes the file, which is readable whatever ended the run.

    Parameters
    ----------
    path : str or Path
        Output file.
    names : list of str
        The master's signal names (``block.port``), in buffer order.
    blocks : iterable of str, optional
        Only these blocks get a channel; all by default.
    metadata : mapping of str to str, optional
        Stored as an MCAP metadata record ``scenario``.
    extra : iterable, optional
        Derived channels (such as :class:`~cosim.scene.SceneChannel`): objects with ``topic``,
        ``schema_name``, ``schema`` (a JSON schema dict) and ``message(t, signals) -> bytes``.
    setup_log : iterable of str, optional
        Lines of the set-up log (the master's ``setup_log``), written on :data:`LOG_TOPIC` at
        ``t0``, one ``foxglove.Log`` message each.
    t0 : float
        The run's start time (the log time of the set-up lines).
    """

    def __init__(self, path: str | Path, names: list[str], blocks: Iterable[str] | None = None,
                 metadata: Mapping[str, str] | None = None, extra: Iterable[Any] | None = None,
                 setup_log: Iterable[str] | None = None, t0: float = 0.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[bytes] | None = self.path.open("wb")
        self._w = Writer(self._fh)
        self._w.start(profile="", library="slungload cosim")
        if metadata:
            self._w.add_metadata("scenario", {str(k): str(v) for k, v in metadata.items()})
        keep = set(blocks) if blocks is not None else None
        groups: dict[str, dict[str, list[tuple[int, int]]]] = {}
        for slot, full in enumerate(names):
            block, _, port = full.partition(".")
            if keep is not None and block not in keep:
                continue
            base, idx = split_index(port)
            groups.setdefault(block, {}).setdefault(base if idx is not None else port, []).append((idx or 0, slot))
        self._channels: list[tuple[int, list[tuple[str, Any]]]] = []
        for block, fields in groups.items():
            props: dict[str, Any] = {"t": {"type": "number", "description": "simulated time, s"}}
            layout: list[tuple[str, Any]] = []
            for base, items in fields.items():
                items.sort()
                if len(items) == 1 and items[0][0] == 0:
                    props[base] = {"type": "number"}
                    layout.append((base, items[0][1]))
                else:
                    props[base] = {"type": "array", "items": {"type": "number"}}
                    layout.append((base, np.array([s for _, s in items], dtype=np.intp)))
            schema = {"type": "object", "title": f"cosim.{block}", "properties": props}
            sid = self._w.register_schema(f"cosim.{block}", "jsonschema", json.dumps(schema).encode())
            cid = self._w.register_channel(f"/{block}", "json", sid)
            self._channels.append((cid, layout))
        self._extra = []
        for ch in extra or ():
            sid = self._w.register_schema(ch.schema_name, "jsonschema", json.dumps(ch.schema).encode())
            self._extra.append((self._w.register_channel(ch.topic, "json", sid), ch))
        ssid = self._w.register_schema("cosim.status", "jsonschema", json.dumps(
            {"type": "object", "properties": {"status": {"type": "string"}, "error": {"type": ["string", "null"]},
                                              "t": {"type": "number"}, "block": {"type": "string"}}}).encode())
        self._status_channel = self._w.register_channel(STATUS_TOPIC, "json", ssid)
        self._last_t = 0.0
        self.messages = 0
        lines = list(setup_log or ())
        if lines:
            lid = self._w.register_channel(LOG_TOPIC, "json", self._w.register_schema(
                "foxglove.Log", "jsonschema", json.dumps(_LOG_SCHEMA).encode()))
            ns = int(round(t0 * 1e9))
            stamp = {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
            for line in lines:
                msg = {"timestamp": stamp, "level": 2, "message": line, "name": "cosim.setup", "file": "", "line": 0}
                self._w.add_message(lid, ns, json.dumps(msg).encode(), ns)

    def __call__(self, t: float, signals: np.ndarray) -> None:
        ns = int(round(t * 1e9))
        self._last_t = t
        for cid, layout in self._channels:
            msg: dict[str, Any] = {"t": t}
            for base, where in layout:
                msg[base] = float(signals[where]) if isinstance(where, int) else signals[where].tolist()
            self._w.add_message(cid, ns, json.dumps(msg, allow_nan=True).encode(), ns)
            self.messages += 1
        for cid, ch in self._extra:
            self._w.add_message(cid, ns, ch.message(t, signals), ns)

    def block_failed(self, t: float, block: str, error: str) -> None:
        """Record on the status topic that observer ``block`` failed at ``t`` (status ``block_failed``)."""
        if self._fh is None:
            return
        ns = round(t * 1e9)
        data = json.dumps({"status": "block_failed", "block": block, "error": error, "t": t}).encode()
        self._w.add_message(self._status_channel, ns, data, ns)

    def close(self, status: str = "ok", error: str | None = None) -> None:
        """Write the status message and finalize the file; later calls do nothing."""
        if self._fh is None:
            return
        ns = int(round(self._last_t * 1e9))
        try:
            data = json.dumps({"status": status, "error": error, "t": self._last_t}).encode()
            self._w.add_message(self._status_channel, ns, data, ns)
            self._w.finish()
        finally:
            self._fh.close()
            self._fh = None


def read_mcap(path: str | Path) -> dict[str, list[dict[str, Any]]]:
    """All messages of an MCAP file written by :class:`McapLogger`, per topic, decoded.

    Examples
    --------
    >>> import tempfile, os, numpy as np
    >>> p = os.path.join(tempfile.mkdtemp(), "r.mcap")
    >>> log = McapLogger(p, ["plant.q[1]", "plant.q[2]", "ctrl.F_x"])
    >>> log(0.0, np.array([1.0, 2.0, 3.0])); log.close()
    >>> read_mcap(p)["/plant"][0]
    {'t': 0.0, 'q': [1.0, 2.0]}
    """
    out: dict[str, list[dict[str, Any]]] = {}
    with open(path, "rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append(json.loads(message.data))
    return out
