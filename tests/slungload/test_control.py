"""Controller blocks: a scenario's controller is exactly the law of `controllers` in the loop."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import build_controller
from cosim import errors
from cosim.run import run_scenario

SCENARIO = """\
name: ctrl
simulation: {{duration: 0.2, step: 0.001}}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
system: {{remove: [estimator]}}
controller: {{name: {law}, step: 0.001, gains: {gains}}}
logging: {{rate: 1000}}
"""


@pytest.mark.parametrize("law, preset, gains", [
    ("composite", "sim-fl", "{preset: sim-fl}"),
    ("superposition", "sim-pd", "{preset: sim-pd, slow: pd}"),
    ("lqr", "lqr", "{preset: lqr}"),
])
def test_block_commands_the_law_of_the_logged_state(tmp_path, fmus, law, preset, gains):
    sc = tmp_path / "c.yaml"
    sc.write_text(SCENARIO.format(law=law, gains=gains))
    r = run_scenario(sc, tmp_path / "out").result
    ctrl = build_controller(preset, law=law)
    q, qd = r["plant.q"], r["plant.qd"]
    cmd = np.column_stack([r["controller.F_x"], r["controller.F_y"], r["controller.tau_z"]])
    for k in (0, 50, 199):
        np.testing.assert_allclose(cmd[k], ctrl(r.time[k], q[k], qd[k]), rtol=1e-12, atol=1e-9)


def test_unknown_preset_is_a_scenario_error(tmp_path, fmus):
    sc = tmp_path / "c.yaml"
    sc.write_text(SCENARIO.format(law="composite", gains="{preset: nope}"))
    with pytest.raises(errors.ScenarioError, match="unknown gain preset 'nope'"):
        run_scenario(sc, tmp_path / "out")
