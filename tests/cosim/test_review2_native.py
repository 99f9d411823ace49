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
