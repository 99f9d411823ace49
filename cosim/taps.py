"""Taps: chosen signals of the master copied at every macro step into a chunk buffer, handed on per chunk."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["Tap", "TAP_CHUNK", "feeder"]

#: Rows of a tap's buffer: the consumer is called once per this many macro steps (a few tens of
#: microseconds of vectorized work per call, so a fraction of a microsecond per step).
TAP_CHUNK = 512


class Tap:
    """Signals ``Master.signals[indices]`` at every macro step, in chunks.

    The master, at every macro step, at the instant the record would take a row (all outputs of
    the step computed, nothing stepped yet), copies ``signals[indices]`` into ``buf[n]`` and the
    time into ``t[n]``, increments ``n``, and calls :meth:`flush` when ``n == len(t)``; once more
    at the end of the run and on a failure. A compiled loop may fill the same buffers.

    Parameters
    ----------
    indices : sequence of int
        Slots of ``Master.signals`` to copy.
    consumer : callable
        ``consumer(t, rows)`` with the filled part of ``t`` ``(n,)`` and ``buf`` ``(n, len(indices))``;
        the arrays are reused afterwards: copy what must be kept.
    chunk : int
        Rows of the buffer.

    Examples
    --------
    >>> got = []
    >>> tap = Tap([2, 0], lambda t, rows: got.append((t.tolist(), rows.tolist())), chunk=2)
    >>> sig = np.array([1.0, 2.0, 3.0])
    >>> for k in range(3):
    ...     tap.put(0.1 * k, sig)
    >>> tap.flush()
    >>> got
    [([0.0, 0.1], [[3.0, 1.0], [3.0, 1.0]]), ([0.2], [[3.0, 1.0]])]
    """

    def __init__(self, indices: Sequence[int] | np.ndarray, consumer: Callable[[np.ndarray, np.ndarray], None],
                 chunk: int = TAP_CHUNK) -> None:
        self.indices = np.asarray(indices, dtype=np.intp).reshape(-1)
        self.buf = np.empty((max(1, int(chunk)), self.indices.size))
        self.t = np.empty(self.buf.shape[0])
        self.n = 0
        self.consumer = consumer

    def put(self, t: float, signals: np.ndarray) -> None:
        """Take one row (the master's Python loop uses :func:`feeder` instead, which is cheaper)."""
        signals.take(self.indices, None, self.buf[self.n])
        self.t[self.n] = t
        self.n += 1
        if self.n == self.t.size:
            self.flush()

    def flush(self) -> None:
        """Hand the filled rows to the consumer and empty the buffer (nothing when it is empty)."""
        n, self.n = self.n, 0   # emptied first: a flush the consumer causes finds nothing to hand on twice
        if n:
            self.consumer(self.t[:n], self.buf[:n])


def feeder(taps: Sequence[Tap], signals: np.ndarray) -> Callable[[float], None] | None:
    """One call per macro step that feeds every tap from ``signals`` (``None`` without taps).

    The row views and bound methods are made once, so a step costs one ``take`` per tap and a
    few assignments (about 0.4 us for one tap of 13 signals).
    """
    if not taps:
        return None
    take = signals.take
    plans = [(tap, tap.indices, list(tap.buf), tap.t, tap.t.size) for tap in taps]
    if len(plans) == 1:   # the usual case (the KPIs' one tap), without the loop
        tap, idx, rows, ts, chunk = plans[0]

        def feed_one(t: float) -> None:
            n = tap.n
            take(idx, None, rows[n])
            ts[n] = t
            tap.n = n = n + 1
            if n == chunk:
                tap.flush()

        return feed_one

    def feed(t: float) -> None:
        for tap, idx, rows, ts, chunk in plans:
            n = tap.n
            take(idx, None, rows[n])
            ts[n] = t
            n += 1
            tap.n = n
            if n == chunk:
                tap.flush()

    return feed
