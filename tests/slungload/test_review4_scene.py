"""review4: failing test: the scene message's stamp carries nsec = 1e9 just below a whole second."""

import json

import numpy as np

from slungload.scene import SceneChannel

__all__: list[str] = []


def test_scene_stamp_nsec_stays_below_one_second():
    """At t = -0.3 + 32300 * 0.001 (= 31.999999999999996, a grid instant of a run from t0 = -0.3 s
    at 1 ms) the stamp must be a valid foxglove Time: 0 <= nsec < 1e9 (here sec 32, nsec 0),
    not sec 31, nsec 1000000000."""
    names = [f"plant.q[{i}]" for i in range(1, 8)]
    ch = SceneChannel(names, (0.75, 0.75, 0.75))
    t = -0.3 + 32300 * 0.001
    assert t < 32.0
    msg = json.loads(ch.message(t, np.zeros(7)))
    stamp = msg["entities"][0]["timestamp"]
    assert 0 <= stamp["nsec"] < 1_000_000_000
    assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == round(t * 1e9)
