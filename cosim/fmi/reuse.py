"""FMU instances kept between the runs of one process and reset for the next (``fmi2Reset``, ``fmi3Reset``)."""

from __future__ import annotations

import functools
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["InstancePool", "active_pool", "reusing", "own_generators"]

_ACTIVE: list[InstancePool] = []


@functools.cache
def own_generators() -> tuple[str, ...]:
    """The ``generationTool`` prefixes of the FMUs the distribution shipping this engine builds (its
    name: their resets are checked bit for bit against fresh instances in its tests); the
    distribution is the one whose console script is this engine's command (looked up once).

    Examples
    --------
    >>> all(isinstance(g, str) for g in own_generators())
    True
    """
    from importlib import metadata

    names = [
        ep.dist.name
        for ep in metadata.entry_points(group="console_scripts")
        if ep.value.startswith("cosim.") and ep.dist is not None
    ]
    return tuple(dict.fromkeys(names))


class InstancePool:
    """Idle FMU instances by what makes them interchangeable: the file (path, size, time), the
    interface, the block name, the adapter and its options.

    While a pool is active (:func:`reusing`), an :class:`~cosim.fmi.block.FmuBlock` whose adapter
    can reset (:attr:`~cosim.fmi.adapter.FmuAdapter.reset_call`) takes an idle instance of the
    same FMU instead of extracting, loading and instantiating it, and gives it back when it is
    closed: terminated and reset (``fmi2Reset`` / ``fmi3Reset``: as if just instantiated), its
    extraction folder kept. An instance whose reset fails is freed. A block whose FMU cannot
    reset gets a fresh instance every time, as without a pool, and so does an FMU whose
    ``generationTool`` the pool does not trust (:attr:`trust`: ours by default). A sweep's workers keep one pool
    for the whole campaign and :meth:`clear` it after a run that did not end ``ok``, so a failed
    instance is never reused.

    Examples
    --------
    >>> pool = InstancePool()
    >>> with reusing(pool):
    ...     active_pool() is pool
    True
    >>> active_pool() is None, pool.stats
    (True, {'fresh': 0, 'reused': 0, 'reset_failed': 0})
    """

    def __init__(self, trust: tuple[str, ...] | None = None) -> None:
        #: ``generationTool`` prefixes whose resets are trusted (default :func:`own_generators`); an
        #: FMU of another tool gets a fresh instance every time: a vendor's faulty ``fmi2Reset`` would
        #: give wrong numbers silently. ``()`` trusts none; pass ``("",)`` to trust every FMU.
        self.trust = own_generators() if trust is None else tuple(trust)
        self._idle: dict[tuple[Any, ...], list[tuple[Any, str]]] = {}
        #: Instances created (``fresh``), taken from the pool (``reused``), freed after a failed reset.
        self.stats = {"fresh": 0, "reused": 0, "reset_failed": 0}

    def admits(self, info: Any) -> bool:
        """Whether an FMU's instances may be reset and reused: its ``generationTool`` is trusted."""
        tool = getattr(info.description, "generationTool", None) or ""
        return any(tool.startswith(t) for t in self.trust)

    @staticmethod
    def key(path: Any, interface: str, name: str, adapter_cls: type, options: dict[str, Any]) -> tuple[Any, ...]:
        """What two blocks must share to share an instance (a rebuilt file has another size or time)."""
        st = os.stat(path)
        return (
            os.fspath(path),
            st.st_size,
            st.st_mtime_ns,
            interface,
            name,
            adapter_cls,
            repr(sorted(options.items())),
        )

    def take(self, key: tuple[Any, ...]) -> tuple[Any, str] | None:
        """An idle ``(adapter, extraction folder)`` for ``key`` (removed from the pool), or None."""
        idle = self._idle.get(key)
        if not idle:
            return None
        self.stats["reused"] += 1
        return idle.pop()

    def give(self, key: tuple[Any, ...], adapter: Any, folder: str) -> None:
        """Reset ``adapter`` and keep it for the next block of ``key``; free it when the reset fails."""
        try:
            adapter.reset()
        except Exception:  # noqa: BLE001 - an instance that cannot reset is freed, the next run gets a fresh one
            self.stats["reset_failed"] += 1
            adapter.close()
            shutil.rmtree(folder, ignore_errors=True)
            return
        self._idle.setdefault(key, []).append((adapter, folder))

    def idle(self) -> int:
        """How many instances wait in the pool."""
        return sum(len(v) for v in self._idle.values())

    def clear(self) -> None:
        """Free every idle instance and remove its extraction folder."""
        idle, self._idle = self._idle, {}
        for entries in idle.values():
            for adapter, folder in entries:
                adapter.close()
                shutil.rmtree(folder, ignore_errors=True)


def active_pool() -> InstancePool | None:
    """The pool blocks take instances from now, or None (every block loads its own)."""
    return _ACTIVE[-1] if _ACTIVE else None


@contextmanager
def reusing(pool: InstancePool) -> Iterator[InstancePool]:
    """Make ``pool`` the active pool inside the ``with`` block (blocks closed there give their instances back)."""
    _ACTIVE.append(pool)
    try:
        yield pool
    finally:
        _ACTIVE.remove(pool)
