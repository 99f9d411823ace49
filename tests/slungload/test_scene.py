"""Tests of slungload.scene: the chain drawn in Foxglove agrees with the plant FMU's own outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.fmi.block import FmuBlock
from cosim.master import Master
from cosim.observe.mcaplog import read_mcap
from cosim.run.outputs import json_safe
from cosim.run.runner import run_scenario
from cosim.system import System
from slungload.scene import SCENE_TOPIC, chain_positions, scene_update


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_platform_position_matches_the_plant_output(plant_fmu, seed):
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-0.4, 0.4, 7)
    lengths = (0.9, 0.6, 0.75)
    params = {f"q_start[{i + 1}]": float(v) for i, v in enumerate(q0)}
    params.update({"L1": lengths[0], "L2": lengths[1], "L3": lengths[2]})
    r = Master(System([FmuBlock("plant", plant_fmu, 1e-3, parameters=params)]), 1e-3).run(n_steps=50)
    for k in (0, -1):
        _, platform, _, _ = chain_positions(r["plant.q"][k], lengths)
        np.testing.assert_allclose(platform, r["plant.p_platform"][k], atol=1e-12)


def test_scene_message_shape():
    msg = scene_update(1.25, np.zeros(7), (0.75, 0.75, 0.75))
    e = msg["entities"][0]
    assert e["timestamp"] == {"sec": 1, "nsec": 250_000_000}
    assert [p["z"] for p in e["lines"][0]["points"]] == [0.0, -0.75, -1.5, -2.25]
    assert e["cubes"][0]["pose"]["orientation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def test_run_writes_a_scene_channel(plant_fmu, tmp_path):
    sc = tmp_path / "s.yaml"
    sc.write_text("name: t\nsimulation: {duration: 0.05}\nlogging: {rate: 100}\n")
    run_scenario(sc, tmp_path / "out")
    log = read_mcap(tmp_path / "out" / "run.mcap")
    assert len(log[SCENE_TOPIC]) == 6 and log[SCENE_TOPIC][0]["entities"][0]["id"] == "slungload"


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_platform_quaternion_is_its_rotation(seed):
    q = np.random.default_rng(seed).uniform(-1.2, 1.2, 7)
    _, _, _, R2 = chain_positions(q, (1.0, 1.0, 1.0))
    o = scene_update(0.0, q, (1.0, 1.0, 1.0))["entities"][0]["cubes"][0]["pose"]["orientation"]
    x, y, z, w = o["x"], o["y"], o["z"], o["w"]
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    np.testing.assert_allclose(R, R2, atol=1e-12)


def _numbers(msg):
    """The message's keys in order and its numbers, flattened."""
    if isinstance(msg, dict):
        keys, nums = [], []
        for k, v in msg.items():
            kk, nn = _numbers(v)
            keys += [k, *kk]
            nums += nn
        return keys, nums
    if isinstance(msg, list):
        out = [_numbers(v) for v in msg]
        return [k for kk, _ in out for k in kk], [n for _, nn in out for n in nn]
    return ([], [msg]) if isinstance(msg, (int, float)) and not isinstance(msg, bool) else ([repr(msg)], [])


@pytest.mark.parametrize("seed", [6, 7])
def test_the_channel_writes_scene_update_to_its_digits(seed):
    """The channel's template gives ``scene_update``'s message, each number to 9 significant digits
    (relative error at most 5e-9), the stamp's integers exact; a non-finite one as null (json_safe)."""
    from slungload.scene import SCENE_DIGITS, SceneChannel

    names = [f"plant.q[{i}]" for i in range(1, 8)] + ["plant.F_x"]
    ch = SceneChannel(names, (0.9, 0.6, 0.75))
    sig = np.random.default_rng(seed).uniform(-1.2, 1.2, 8)
    assert SCENE_DIGITS == 9
    for t in (0.0, 1.25, 7.999, 3e9):
        got, want = _numbers(json.loads(ch.message(t, sig))), _numbers(scene_update(t, sig[:7], (0.9, 0.6, 0.75)))
        assert got[0] == want[0]
        assert got[1][:2] == want[1][:2] and all(isinstance(x, int) for x in got[1][:2])  # sec, nsec
        np.testing.assert_allclose(got[1], want[1], rtol=5e-9, atol=0)
    sig[2] = np.nan
    assert ch.message(0.5, sig) == json.dumps(json_safe(scene_update(0.5, sig[:7], (0.9, 0.6, 0.75)))).encode()


def _strict(text):
    """``text`` parsed as strict JSON (RFC 8259): a ``NaN`` or ``Infinity`` token raises."""

    def refuse(token):
        raise ValueError(f"not strict JSON: {token}")

    return json.loads(text, parse_constant=refuse)


def test_a_scene_with_nan_is_strict_json_with_null():
    """A non-finite state (an observer dropped, a diverged plant) gives a scene Foxglove parses:
    each number that is not finite is ``null`` (cosim.run.outputs.json_safe), the others as written."""
    from slungload.scene import SceneChannel

    names = [f"plant.q[{i}]" for i in range(1, 8)]
    ch = SceneChannel(names, (0.75, 0.75, 0.75))
    q = np.zeros(7)
    q[0] = np.nan
    msg = _strict(ch.message(0.5, q))
    entity = msg["entities"][0]
    assert entity["timestamp"] == {"sec": 0, "nsec": 500_000_000}
    assert entity["lines"][0]["points"][0] == {"x": 0.0, "y": 0.0, "z": 0.0}  # the origin, finite
    assert entity["spheres"][1]["pose"]["position"] == {"x": None, "y": None, "z": None}  # the load


def test_scene_stamp_nsec_stays_below_one_second():
    """At t = -0.3 + 32300 * 0.001 (= 31.999999999999996, a grid instant of a run from t0 = -0.3 s
    at 1 ms) the stamp must be a valid foxglove Time: 0 <= nsec < 1e9 (here sec 32, nsec 0),
    not sec 31, nsec 1000000000; a negative time has a negative sec and nsec in range."""
    from slungload.scene import SceneChannel

    names = [f"plant.q[{i}]" for i in range(1, 8)]
    ch = SceneChannel(names, (0.75, 0.75, 0.75))
    t = -0.3 + 32300 * 0.001
    assert t < 32.0
    for when, stamp_want in ((t, {"sec": 32, "nsec": 0}), (-0.3, {"sec": -1, "nsec": 700_000_000})):
        stamp = json.loads(ch.message(when, np.zeros(7)))["entities"][0]["timestamp"]
        assert 0 <= stamp["nsec"] < 1_000_000_000
        assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == round(when * 1e9)
        assert stamp == stamp_want
