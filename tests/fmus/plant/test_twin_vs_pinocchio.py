"""Cross-check of the generated plant twin against the independent Pinocchio reference."""

from __future__ import annotations

import numpy as np
import pytest

import fmus.plant.twin as twin_module
from tests.reference.pinocchio_plant import DEFAULT_PARAMS, PinocchioPlant

SEED = 7_302_025
N_STATES = 20
#: Allowed error: |twin - ref| <= RTOL * (|ref| + max|ref|) elementwise, i.e. relative to
#: each entry with a floor relative to the largest entry of the same quantity.
RTOL = 1e-10


def random_params(seed: int) -> dict:
    """Non-default physical parameters, with a hook mass, Ixx != Iyy and joint damping."""
    rng = np.random.default_rng(seed)
    return {
        "L1": rng.uniform(0.3, 3.0),
        "L2": rng.uniform(0.2, 1.2),
        "L3": rng.uniform(0.2, 1.5),
        "m_cable1": rng.uniform(0.02, 0.6),
        "m_cable2": rng.uniform(0.02, 0.6),
        "m_cable3": rng.uniform(0.02, 0.3),
        "m_hook": rng.uniform(0.1, 1.5),
        "m_platform": rng.uniform(1.0, 9.0),
        "I_platform": tuple(rng.uniform(0.02, 0.2, 3)),
        "m_load": rng.uniform(0.2, 6.0),
        "g": rng.uniform(9.78, 9.83),
        "d_joint": tuple(rng.uniform(0.0, 0.8, 7)),
    }


PARAM_CASES = {"default": None, "random_a": random_params(SEED + 1), "random_b": random_params(SEED + 2)}


def random_states(seed: int, n: int = N_STATES) -> list[dict]:
    """Seeded random states and inputs (q away from the Rx-Ry-Rz gimbal lock at |q2| = pi/2)."""
    rng = np.random.default_rng(seed)
    return [
        {
            "q": rng.uniform(-1.2, 1.2, 7),
            "qd": rng.uniform(-2.5, 2.5, 7),
            "u": rng.normal(0.0, 5.0, 3),
            "F_wind_platform": rng.normal(0.0, 3.0, 3),
            "F_wind_load": rng.normal(0.0, 1.0, 3),
            "a_suspension": rng.normal(0.0, 1.5, 3),
        }
        for _ in range(n)
    ]


STATES = random_states(SEED)


def assert_close(name: str, got, ref) -> None:
    """Elementwise ``|got - ref| <= RTOL (|ref| + max|ref|)``, with a readable message."""
    got, ref = np.asarray(got, float), np.asarray(ref, float)
    assert got.shape == ref.shape, f"{name}: shape {got.shape} != {ref.shape}"
    tol = RTOL * (np.abs(ref) + np.abs(ref).max())
    err = np.abs(got - ref)
    bad = err > tol
    assert not bad.any(), (
        f"{name}: max error {err.max():.3e} (max |ref| {np.abs(ref).max():.3e}) at {np.argwhere(bad)[:5].tolist()}"
    )


@pytest.fixture(scope="module", params=["python", "c"])
def backend(request) -> str:
    return request.param


@pytest.fixture(scope="module", params=list(PARAM_CASES))
def pair(request, backend):
    """(twin, reference) built from the same parameter dict."""
    params = PARAM_CASES[request.param]
    return twin_module.PlantTwin(params, backend=backend), PinocchioPlant(params)


def test_parameter_cases_are_non_default():
    for name in ("random_a", "random_b"):
        p = PARAM_CASES[name]
        assert p["m_hook"] > 0 and min(p["d_joint"]) >= 0 and max(p["d_joint"]) > 0
        assert set(p) == set(DEFAULT_PARAMS)


@pytest.mark.parametrize("k", range(N_STATES))
def test_twin_matches_pinocchio(pair, k):
    twin, ref = pair
    s = STATES[k]
    q, qd = s["q"], s["qd"]
    assert_close("mass_matrix", twin.mass_matrix(q), ref.mass_matrix(q))
    assert_close("bias", twin.bias(q, qd), ref.bias(q, qd))
    assert_close("bias(a_suspension)", twin.bias(q, qd, s["a_suspension"]), ref.bias(q, qd, s["a_suspension"]))
    assert_close("jacobian", twin.jacobian(q), ref.jacobian(q))
    for name, got, want in zip(("Jp", "Jl"), twin.point_jacobians(q), ref.point_jacobians(q)):
        assert_close(name, got, want)
    inputs = (s["u"], s["F_wind_platform"], s["F_wind_load"], s["a_suspension"])
    assert_close("forward_dynamics", twin.forward_dynamics(q, qd, *inputs), ref.forward_dynamics(q, qd, *inputs))
    assert_close("forward_dynamics(no inputs)", twin.forward_dynamics(q, qd), ref.forward_dynamics(q, qd))
    assert_close("energy", twin.energy(q, qd), ref.energy(q, qd))
    qdd = twin.forward_dynamics(q, qd, *inputs)
    assert_close("suspension_force", twin.suspension_force(q, qd, qdd, *inputs), ref.suspension_force(q, qd, *inputs))
