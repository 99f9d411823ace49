"""The journal of a sweep: one JSON line per finished run, appended and fsynced as runs finish."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from cosim.run.outputs import json_line

__all__ = ["Journal"]


class Journal:
    """An append-only JSON-lines file of run records, keyed by the case's content hash ``id``.

    Keys keep their order (the KPIs in the order kpis.json has them). Each record is written with
    one ``write`` of a whole line and ``fsync``-ed before the next run is counted, so an
    interrupted sweep loses at most the runs in flight. A last line left incomplete by a hard
    kill (power loss, SIGKILL mid-write) is dropped when the journal is opened again.

    Examples
    --------
    >>> import tempfile
    >>> j = Journal(Path(tempfile.mkdtemp()) / "journal.jsonl")
    >>> j.append({"id": "a1", "status": "ok"})
    >>> sorted(j.read())
    ['a1']
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fd: int | None = None

    def read(self) -> dict[str, dict[str, Any]]:
        """The records by id (the first of duplicates wins); a torn last line is cut off."""
        if not self.path.exists():
            return {}
        raw = self.path.read_bytes()
        good = raw.rfind(b"\n") + 1
        if good < len(raw):  # a torn last line: cut it so appends stay aligned
            with open(self.path, "r+b") as f:
                f.truncate(good)
                f.flush()
                os.fsync(f.fileno())
        out: dict[str, dict[str, Any]] = {}
        for line in raw[:good].splitlines():
            if not line.strip():
                continue
            rec = json.loads(line)
            out.setdefault(str(rec["id"]), rec)
        return out

    def append(self, record: dict[str, Any]) -> None:
        """Append ``record`` as one line and flush it to disk."""
        if self._fd is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        line = json_line(record).encode()
        os.write(self._fd, line)
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
