"""review2: defects found in the native loop (native blocks, multi-step C calls); each test fails
while the defect is there (the lead decides the fix)."""

from __future__ import annotations

import numpy as np

from cosim.master import Master

from .test_native_block import PATHS, H, N, Tap, _system, gain_lib, loop_fmu  # noqa: F401 - the fixtures


class SwappingTap(Tap):
    """A tap that hands its filled chunk away and takes a fresh buffer at each flush (the
    double-buffering a writer thread wants); the taps' contract (cosim/README.md) does not
    forbid it, and the per-step loop reads ``buf`` and ``t`` anew at every row."""

    def __init__(self, indices, chunk):
        super().__init__(indices, chunk)
        self.handed: list[tuple[np.ndarray, np.ndarray]] = []   # kept alive: no use-after-free here

    def flush(self):
        self.chunks.append((self.t[: self.n], self.buf[: self.n]))   # handed over, not copied
        self.handed.append((self.t, self.buf))
        self.buf, self.t = np.zeros_like(self.buf), np.zeros_like(self.t)
        self.n = 0


def _tap_run(path, fmu, lib, tap):
    m = Master(_system(fmu, lib), H)
    m.native, m.native_steps = path != "python", path == "multi-step"
    m.taps.append(tap)
    m.run(n_steps=N)
    return tap


def test_review2_a_tap_that_swaps_its_buffer_at_flush_gets_every_row_on_every_path(loop_fmu, gain_lib):  # noqa: F811 - fixtures
    """REVIEW2 DEFECT (lost data, memory safety): StepRun (cosim/fmu_group.py) stores the address
    of each tap's ``buf`` and ``t`` once, when the run starts; after a flush that replaces them,
    fg_steps keeps writing into the old arrays (freed memory once the tap drops them) and the
    rows of the new ones stay zero. The per-step path gets every row."""
    taps = {p: _tap_run(p, loop_fmu, gain_lib, SwappingTap([0, 1], 8)) for p in PATHS}
    ref_t, ref_rows = taps["python"].rows()
    assert len(ref_t) == 61 and np.ptp(ref_rows[:, 0]) > 0.1
    for path in ("per-step", "multi-step"):
        t, rows = taps[path].rows()
        assert t.tobytes() == ref_t.tobytes(), path
        assert rows.tobytes() == ref_rows.tobytes(), path


class GuardedTap(Tap):
    """A tap whose ``buf`` and ``t`` are the head of larger arrays: anything written past them
    lands in the guard (large enough for every row of a run: the test itself corrupts nothing),
    which must stay zero."""

    def __init__(self, indices, chunk, t_dtype=np.float64):
        super().__init__(indices, chunk)
        self.big_buf = np.zeros((chunk + N + 16, len(self.indices)))   # room for every row of a run
        self.big_t = np.zeros(2 * (chunk + N + 16), dtype=t_dtype)
        self.buf, self.t = self.big_buf[:chunk], self.big_t[:chunk]

    def guards_clean(self):
        return not self.big_buf[len(self.t):].any() and not self.big_t[len(self.t):].any()


def test_review2_a_tap_with_a_float32_time_column_is_written_as_on_the_per_step_path(loop_fmu, gain_lib):  # noqa: F811
    """REVIEW2 DEFECT (memory safety): Master._step_run checks that a tap's ``buf`` is float64 and
    C-contiguous but not ``t``'s dtype; fg_steps writes each time as a double into ``t``, so a
    float32 ``t`` (which the per-step path fills correctly, rounded) gets garbage in its first
    half and the rest is written past its end (a heap overflow when nothing guards it)."""
    taps = {p: _tap_run(p, loop_fmu, gain_lib, GuardedTap([0], 8, np.float32)) for p in PATHS}
    ref_t, _ = taps["python"].rows()
    assert ref_t.dtype == np.float32 and len(ref_t) == N + 1
    for path in ("per-step", "multi-step"):
        t, _ = taps[path].rows()
        assert taps[path].guards_clean(), f"{path}: written past the tap's t"
        assert t.tobytes() == ref_t.tobytes(), path


class NoResetTap(GuardedTap):
    """A tap that breaks the contract: its flush keeps ``n`` (never resets it)."""

    def flush(self):
        self.chunks.append((self.t[: self.n].copy(), self.buf[: self.n].copy()))


def test_review2_a_tap_that_does_not_reset_its_count_is_an_error_not_a_write_past_its_buffer(loop_fmu, gain_lib):  # noqa: F811
    """REVIEW2 DEFECT (memory safety): fg_tap rows are written at ``n`` without checking
    ``n < chunk``; a tap whose flush does not reset ``n`` makes the per-step path raise
    (IndexError from ``tap.buf[n]``) but fg_steps writes row after row past the tap's arrays."""
    outcome = {}
    for path in PATHS:
        tap = NoResetTap([0, 1], 8)
        try:
            _tap_run(path, loop_fmu, gain_lib, tap)
            outcome[path] = "ran"
        except IndexError:
            outcome[path] = "IndexError"
        assert tap.guards_clean(), f"{path}: written past the tap's arrays"
    assert outcome == {p: "IndexError" for p in PATHS}


def test_review2_a_tap_of_a_negative_index_takes_the_same_signal_on_every_path(loop_fmu, gain_lib):  # noqa: F811
    """REVIEW2 DEFECT (wrong result, out-of-bounds read): the per-step path takes a tap's signals
    with ``sig.take(indices)`` (index -1: the last signal; out of range: IndexError); fg_steps
    reads ``sig[idx]`` unchecked, so -1 reads the double before the signal buffer."""
    taps = {p: _tap_run(p, loop_fmu, gain_lib, Tap([-1], 8)) for p in PATHS}
    _, ref_rows = taps["python"].rows()
    assert len(ref_rows) == N + 1 and np.all(ref_rows == ref_rows[0]) and ref_rows[0, 0] == 0.3   # gain.c
    for path in ("per-step", "multi-step"):
        _, rows = taps[path].rows()
        assert rows.tobytes() == ref_rows.tobytes(), path


class FailingFlushTap(Tap):
    """A tap whose writer fails (a full disk): flush raises."""

    def flush(self):
        raise OSError("no space left on device")


class ClosingListener:
    def __init__(self):
        self.closed = None

    def __call__(self, t, sig):
        pass

    def close(self, status, error):
        self.closed = (status, error)


def test_review2_a_tap_that_fails_to_flush_does_not_skip_closing_the_blocks_nor_hide_the_failure(loop_fmu, gain_lib):  # noqa: F811
    """REVIEW2 DEFECT (lost data): Master.run calls _flush_taps() before _finish() and before
    attaching the partial record to the exception (cosim/master.py, the ``except`` and the normal
    end): a tap's flush that raises skips closing every block (FMU instances never freed,
    listeners never closed) and, when the run had failed, replaces the run's error and drops its
    partial record (no ``exc.result``: cosim.run then writes an empty record)."""
    from cosim import errors

    m = Master(_system(loop_fmu, gain_lib, gain={"fail_at": 0.255}), H)
    listener = ClosingListener()
    m.listeners.append(listener)
    m.taps.append(FailingFlushTap([0], 1000))      # never full: flushed only at the end
    try:
        m.run(n_steps=N)
        raised = None
    except Exception as exc:  # noqa: BLE001 - which exception, and what it carries, is the point
        raised = exc
    assert listener.closed is not None, "the listeners (and blocks) were never closed"
    assert isinstance(raised, errors.StepError), repr(raised)          # the run's own failure
    assert len(raised.result.time) == 26                                # its partial record
