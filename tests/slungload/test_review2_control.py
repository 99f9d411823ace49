"""review2: defects found in slungload.control.LawBlock as a native block (the C law's state,
shared by the ctypes path and the compiled loop); each test fails while the defect is there."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import build_controller
from cosim.blocks import PythonBlock
from cosim.master import Master
from cosim.system import System

Q0 = [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
WRENCH = ["controller.F_x", "controller.F_y", "controller.tau_z"]


class _Held(PythonBlock):
    """q held at Q0, qd at zero: the law's integrator winds up step after step."""

    input_ports = {}
    output_ports = {"q": 7, "qd": 7}
    direct_feedthrough = False

    def step(self, t, inputs):
        return {"q": np.array(Q0), "qd": np.zeros(7)}


def _law(backend="c"):
    return build_controller("sim-fl", law="composite", gains={"K_is": [200.0, 200.0, 50.0]}, backend=backend)


def _master(block):
    s = System([_Held("src", block.step_size), block], [("src.q", "controller.q"), ("src.qd", "controller.qd")])
    return Master(s, block.step_size)


@pytest.mark.parametrize("backend", ["c", "python"])
def test_review2_a_second_run_of_the_same_master_starts_the_law_from_zero(backend):
    """REVIEW2 DEFECT (wrong result): LawBlock (slungload/control.py) has no setup(), so the
    law's integrator (and, for backend c, the C step's state: its command awaiting anti-windup)
    carries over from one run to the next, while every FMU block restarts at setup(t0): the
    second run of the same Master (or a new Master on the same blocks) differs from the first."""
    from slungload.control import LawBlock

    b = LawBlock("controller", 0.001, _law(backend))
    m = _master(b)
    r1 = m.run(n_steps=200)
    assert np.abs(b.law.integral).max() > 1e-3       # the integrator moved
    r2 = m.run(n_steps=200)
    for c in WRENCH:
        assert r2[c].tobytes() == r1[c].tobytes(), c


def test_review2_the_c_law_integrates_over_the_block_step_it_has_when_it_runs():
    """REVIEW2 DEFECT (minor, wrong result): LawBlock asks the law for its native block with the
    step_size of construction (``native(self.step_size)`` in __init__), and the C context keeps
    that dt; the Python path before this change passed ``self.step_size`` at every call. A block
    whose step_size is set afterwards (an attribute the engine's own tests set) integrates with
    the old dt."""
    from slungload.control import LawBlock

    moved = LawBlock("controller", 0.001, _law())
    moved.step_size = 0.002
    fresh = LawBlock("controller", 0.002, _law())
    r_moved, r_fresh = _master(moved).run(n_steps=100), _master(fresh).run(n_steps=100)
    assert np.abs(fresh.law.integral).max() > 1e-3
    assert moved.law.integral.tolist() == fresh.law.integral.tolist()
    for c in WRENCH:
        assert r_moved[c].tobytes() == r_fresh[c].tobytes(), c
