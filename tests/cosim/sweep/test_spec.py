"""Sweep files: keys, each kind of axis, grids, zips, random samples, and problems with file and line."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import errors
from cosim.sweep.spec import key_path, load_sweep, parse_sweep, set_key


@pytest.mark.parametrize(
    "key, path",
    [
        ("plant.m_load", ("parameters", "plant.m_load")),
        ("parameters.actuator.F_max", ("parameters", "actuator.F_max")),
        ("plant.d_joint[3]", ("parameters", "plant.d_joint[3]")),
        ("seed", ("seed",)),
        ("initial_state.q[3]", ("initial_state", "q", 3)),
        ("controller.gains.K_ps", ("controller", "gains", "K_ps")),
        ("disturbances[0].value[1]", ("disturbances", 0, "value", 1)),
        ("events[0].set.actuator.motor_ok[2]", ("events", 0, "set", "actuator.motor_ok[2]")),
    ],
)
def test_key_path(key, path):
    assert key_path(key) == path


@pytest.mark.parametrize("key", ["m_load", "parameters.m_load", "initial_state.q[x]"])
def test_key_path_refuses(key):
    with pytest.raises(ValueError):
        key_path(key)


def test_set_key_creates_mappings_but_not_list_elements():
    d = {"initial_state": {"q": [0.0, 1.0]}}
    set_key(d, ("controller", "gains", "K"), 2.0)
    set_key(d, ("initial_state", "q", 1), 5.0)
    assert d == {"initial_state": {"q": [0.0, 5.0]}, "controller": {"gains": {"K": 2.0}}}
    with pytest.raises(ValueError, match=r"no element \[2\]"):
        set_key(d, ("initial_state", "q", 2), 1.0)


def test_axis_kinds_and_grid_order(write_sweep):
    sw = load_sweep(
        write_sweep("""\
name: kinds
base: short.yaml
grid:
  - {key: plant.m_load, values: [1.4, 14]}
  - {key: actuator.F_max, linspace: {start: 10, stop: 30, num: 3}}
  - zip:
      - {key: plant.L1, logspace: {start: 0.5, stop: 2.0, num: 2}}
      - {key: estimator.seed, name: seed, range: {start: 3, stop: 5, step: 2}}
""")
    )
    cases = sw.cases()
    assert len(cases) == 2 * 3 * 2
    assert [c.index for c in cases] == list(range(12))
    assert cases[0].values == {"plant.m_load": 1.4, "actuator.F_max": 10.0, "plant.L1": 0.5, "seed": 3}
    assert cases[1].values == {"plant.m_load": 1.4, "actuator.F_max": 10.0, "plant.L1": 2.0, "seed": 5}
    assert cases[2].values["actuator.F_max"] == 20.0
    assert cases[-1].values == {"plant.m_load": 14, "actuator.F_max": 30.0, "plant.L1": 2.0, "seed": 5}
    p = cases[-1].scenario["parameters"]
    assert p == {"plant.m_load": 14, "actuator.F_max": 30.0, "plant.L1": 2.0, "estimator.seed": 5}
    assert cases[-1].scenario["initial_state"]["q"][0] == 0.15  # the base is kept
    assert len({c.id for c in cases}) == 12


def test_random_samples_are_the_seeded_draws(write_sweep):
    text = """\
name: mc
base: short.yaml
set: {simulation.duration: 0.2}
random:
  samples: 5
  seed: 42
  axes:
    - {key: initial_state.q, uniform: [-0.3, 0.3], size: 7}
    - {key: plant.m_load, loguniform: [0.14, 100]}
    - {key: actuator.F_max, normal: [20, 2]}
"""
    sw = load_sweep(write_sweep(text))
    rng = np.random.Generator(np.random.PCG64(42))
    q = rng.uniform(-0.3, 0.3, (5, 7))
    m = np.exp(rng.uniform(np.log(0.14), np.log(100), (5, 1)))[:, 0]
    f = rng.normal(20, 2, (5, 1))[:, 0]
    cases = sw.cases()
    assert [c.scenario["initial_state"]["q"] for c in cases] == q.tolist()
    assert [c.values["plant.m_load"] for c in cases] == m.tolist()
    assert [c.values["actuator.F_max"] for c in cases] == f.tolist()
    assert cases[2].values["initial_state.q[6]"] == q[2, 6]
    assert all(c.scenario["simulation"]["duration"] == 0.2 for c in cases)
    assert sw.columns()[:8] == [f"initial_state.q[{i}]" for i in range(7)] + ["plant.m_load"]
    again = load_sweep(write_sweep(text, name="again.yaml")).cases()
    assert [c.id for c in again] == [c.id for c in cases]


def test_grid_crossed_with_random_samples(write_sweep):
    sw = load_sweep(
        write_sweep("""\
name: roa
base: short.yaml
grid:
  - {key: controller.gains.preset, values: [sim-fl, lqr]}
random: {samples: 3, seed: 1, axes: [{key: "initial_state.q[0]", uniform: [-0.3, 0.3]}]}
""")
    )
    cases = sw.cases()
    assert [c.values["controller.gains.preset"] for c in cases] == ["sim-fl"] * 3 + ["lqr"] * 3
    q = [c.values["initial_state.q[0]"] for c in cases]
    assert q[:3] == q[3:]  # the same samples at every grid point
    assert cases[0].scenario["initial_state"]["q"][1:] == [0.2, 0.1, 0.0, 0.0, -0.1, -0.15]


def _problems(text: str, path: str = "s.yaml") -> list[str]:
    with pytest.raises(errors.ScenarioError) as e:
        parse_sweep(text, path)
    return e.value.problems


def test_schema_problems_name_file_line_and_key():
    probs = _problems("""\
name: bad
grid:
  - {key: plant.m_load, values: [1, 2], step: 3}
  - {key: plant.L1, linspace: {start: 0, stop: 1}}
random: {samples: 0, seed: 1, axes: [{key: x.y, uniform: [0, 1], gaussian: 2}]}
keep_logs: some
""")
    assert probs == [
        "s.yaml:3: key 'grid[0].step': unknown key (expected one of: key, linspace, logspace, name, range, values)",
        "s.yaml:4: key 'grid[1].linspace': 'num' is required",
        (
            "s.yaml:5: key 'random.axes[0].gaussian': unknown key (expected one of: key, loguniform, name, normal, "
            "size, uniform)"
        ),
        "s.yaml:5: key 'random.samples': 0 is less than the minimum of 1",
        "s.yaml:6: key 'keep_logs': expected one of failed, all, none, got 'some'",
    ]


def test_no_axes_at_all():
    assert _problems("name: empty\nbase: default\n") == [
        "s.yaml:1: key '<top>': give at least one of: grid, random, bisect"
    ]


def test_key_and_zip_problems():
    probs = _problems("""\
name: bad
grid:
  - {key: m_load, values: [1, 2]}
  - zip:
      - {key: plant.L1, values: [1, 2]}
      - {key: plant.L2, values: [1, 2, 3]}
""")
    assert probs[0].startswith("s.yaml:3: key 'grid[0].key': 'm_load' is neither a scenario key")
    assert probs[1] == "s.yaml:4: key 'grid[1].zip': zipped axes need equal lengths, got plant.L1: 2, plant.L2: 3"


def test_generated_scenarios_are_checked_against_the_scenario_schema():
    probs = _problems("""\
name: bad
base: default
grid:
  - {key: simulation.duration, values: [1.0, -1.0]}
  - {key: logging.speed, values: [2]}
""")
    assert any(
        p.startswith(
            "s.yaml:4: axis 'simulation.duration': in the generated scenario, key "
            "'simulation.duration': -1.0 is less than or equal to the minimum of 0"
        )
        for p in probs
    )
    assert any(
        p.startswith("s.yaml:5: axis 'logging.speed': in the generated scenario, key 'logging.speed': unknown key")
        for p in probs
    )


def test_axis_into_a_missing_list_element():
    probs = _problems("name: bad\nbase: default\ngrid:\n  - {key: 'initial_state.q[9]', values: [0.1]}\n")
    assert probs == ["s.yaml:4: axis 'initial_state.q[9]': the base scenario has no element [9] there"]


def test_bad_base_file(tmp_path):
    with pytest.raises(errors.ScenarioError, match=r"key 'base': .*cannot read scenario file"):
        parse_sweep("name: x\nbase: missing.yaml\ngrid: [{key: seed, values: [1]}]\n", tmp_path / "s.yaml")


def test_a_random_draw_outside_the_scenario_schema_is_found():
    # 40 draws of N(0.5, 0.5): some durations are negative; the check finds them through the extremes
    probs = _problems("""\
name: bad
base: default
random:
  samples: 40
  seed: 3
  axes:
    - {key: plant.m_load, uniform: [1, 2]}
    - {key: simulation.duration, normal: [0.5, 0.5]}
""")
    rng = np.random.Generator(np.random.PCG64(3))
    rng.uniform(1, 2, (40, 1))
    d = rng.normal(0.5, 0.5, (40, 1))[:, 0]
    assert d.min() < 0 < d.max()
    assert probs and all(
        p.startswith("s.yaml:8: axis 'simulation.duration': in the generated scenario, key 'simulation.duration': -")
        for p in probs
    )
    assert any(
        f"'simulation.duration': {float(d.min())!r} is less than or equal to the minimum of 0" in p for p in probs
    )


def test_sweep_file_read_as_a_scenario_file_is(tmp_path):
    """A sweep file is read like a scenario file: missing, not UTF-8 (with the line), too large."""
    with pytest.raises(errors.ScenarioError, match="cannot read sweep file"):
        load_sweep(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"name: x\nbase: \xff\n")
    with pytest.raises(
        errors.ScenarioError,
        match=r"bad.yaml:2: not a text file in UTF-8: byte 0xff at offset 14 "
        r"\(a sweep is a YAML text file\)",
    ):
        load_sweep(bad)
    big = tmp_path / "big.yaml"
    big.write_text("#" * (256 * 1024 + 1))
    with pytest.raises(errors.ScenarioError, match="262145 bytes, above the limit of 262144 bytes for a sweep file"):
        load_sweep(big)
