"""The estimator's generated model: C equals Python, Jacobians equal finite differences, and the
platform-only model is the plant's with the load removed."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from fmus.build import twin_library
from fmus.estimator.generated import estimator_model as py
from fmus.plant.twin import PlantParams, PlantTwin

P5 = np.array([0.75, 0.15, 0.32, 0.0, 5.56, 0.0646, 0.0646, 0.0682])
P7 = PlantParams().vector()[1:]
G = np.array([9.81])
U = np.array([1.5, -0.7, 0.3])


class _C:
    """The generated C functions through ctypes (inputs and outputs as numpy buffers)."""

    def __init__(self):
        self.lib = ctypes.CDLL(str(twin_library("estimator_model")))

    def __call__(self, name, *args):
        ins, outs = py.SIGNATURES[name]
        bufs = [np.ascontiguousarray(a, dtype=float) for a in args]
        bufs += [np.zeros(n) for n in outs]
        assert [b.size for b in bufs[: len(ins)]] == list(ins)
        fn = getattr(self.lib, f"estimator_model_{name}")
        fn.restype = None
        fn(*[ctypes.c_void_p(b.ctypes.data) for b in bufs])
        return bufs[len(ins) :]


@pytest.fixture(scope="module")
def c_model():
    return _C()


def _points(seed):
    rng = np.random.default_rng(seed)
    x5 = rng.uniform(-0.5, 0.5, 11)
    x5[10] = rng.uniform(0.5, 1.2)
    x7 = rng.uniform(-0.5, 0.5, 15)
    x7[14] = rng.uniform(0.5, 1.2)
    return x5, x7, rng.normal(size=5), rng.normal(size=7)


def _args(name, x5, x7, a5, a7):
    return {
        "platform_dynamics": (x5, P5, G),
        "platform_residual_jacobian": (x5, a5, U, P5, G),
        "platform_measurement": (x5, P5),
        "platform_frame": (x5,),
        "full_residual_jacobian": (x7, a7, U, P7, G),
        "full_measurement": (x7, a7, P7, G),
    }[name]


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("name", sorted(py.SIGNATURES))
def test_c_equals_python(c_model, name, seed):
    args = _args(name, *_points(seed))
    for got, ref in zip(c_model(name, *args), getattr(py, name)(*args)):
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_platform_frame_is_the_measurement_s(c_model, seed):
    """platform_frame gives platform_measurement's omega and R2 alone, equal to rounding (the
    generator's common subexpressions differ between the two functions)."""
    x5 = _points(seed)[0]
    w2, R2 = c_model("platform_frame", x5)
    full = c_model("platform_measurement", x5, P5)
    np.testing.assert_allclose(w2, full[2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(R2, full[3], rtol=0, atol=1e-15)


def _qdd5(c, x):
    M, h, J = c("platform_dynamics", x, P5, G)
    return np.linalg.solve(M.reshape(5, 5), J.reshape(3, 5).T @ U - h), M.reshape(5, 5)


def _qdd7(x):
    tw = PlantTwin(PlantParams(L1=x[14]))
    return tw.forward_dynamics(x[:7], x[7:14], U), tw.mass_matrix(x[:7])


def _central(fn, x, eps=1e-6):
    cols = []
    for j in range(len(x)):
        d = np.zeros(len(x))
        d[j] = eps
        cols.append((fn(x + d) - fn(x - d)) / (2 * eps))
    return np.array(cols).T


@pytest.mark.parametrize("seed", range(3))
def test_platform_state_jacobian_is_exact(c_model, seed):
    """dqdd/dx = -M^-1 dr/dx equals central differences of qdd(x)."""
    x = _points(seed)[0]
    qdd, M = _qdd5(c_model, x)
    dr = c_model("platform_residual_jacobian", x, qdd, U, P5, G)[0].reshape(5, 11)
    fd = _central(lambda y: _qdd5(c_model, y)[0], x)
    np.testing.assert_allclose(-np.linalg.solve(M, dr), fd, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("seed", range(2))
def test_full_state_jacobian_is_exact(c_model, seed):
    x = _points(seed)[1]
    qdd, M = _qdd7(x)
    dr = c_model("full_residual_jacobian", x, qdd, U, P7, G)[0].reshape(7, 15)
    fd = _central(lambda y: _qdd7(y)[0], x)
    np.testing.assert_allclose(-np.linalg.solve(M, dr), fd, rtol=1e-6, atol=1e-6)


def test_measurement_jacobians_are_exact(c_model):
    x5, x7, _, _ = _points(7)
    H = c_model("platform_measurement", x5, P5)[1].reshape(6, 11)
    fd = _central(lambda y: c_model("platform_measurement", y, P5)[0], x5)
    np.testing.assert_allclose(H, fd, rtol=1e-7, atol=1e-8)

    def z7(y):
        return c_model("full_measurement", y, _qdd7(y)[0], P7, G)[0]

    qdd, M = _qdd7(x7)
    _, Hx, Hacc = c_model("full_measurement", x7, qdd, P7, G)
    dr = c_model("full_residual_jacobian", x7, qdd, U, P7, G)[0].reshape(7, 15)
    H = Hx.reshape(12, 15)
    H[6:9] += Hacc.reshape(3, 7) @ -np.linalg.solve(M, dr)
    np.testing.assert_allclose(H, _central(z7, x7), rtol=1e-6, atol=1e-6)


def test_platform_model_is_the_plant_without_its_load(c_model):
    """With m_load = m_cable3 = 0 the plant's first five joints obey the platform model,
    whatever q6, q7 are, and the full measurement equals the plant's outputs."""
    x5, x7, _, _ = _points(3)
    params = PlantParams(L1=x5[10], m_platform=P5[4], m_cable3=0.0, m_load=0.0)
    tw = PlantTwin(params)
    q = np.r_[x5[:5], 0.4, -0.3]
    qd = np.r_[x5[5:10], 0.2, 0.1]
    M7, h7, J7, _, _ = tw.dynamics_terms(q, qd)
    M, h, J = c_model("platform_dynamics", x5, P5, G)
    np.testing.assert_allclose(M.reshape(5, 5), M7[:5, :5], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(h, h7[:5], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(J.reshape(3, 5), J7[:, :5], rtol=1e-12, atol=1e-14)

    tw = PlantTwin(PlantParams(L1=x7[14]))
    qdd = tw.forward_dynamics(x7[:7], x7[7:14])
    z = c_model("full_measurement", x7, qdd, P7, G)[0]
    kin = tw.kinematics(x7[:7], x7[7:14])
    np.testing.assert_allclose(z[:3], kin["v_platform_body"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(z[3:6], kin["euler_platform"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(z[6:9], tw.load_imu_acc(x7[:7], x7[7:14], qdd), rtol=1e-12)
    np.testing.assert_allclose(z[9:12], kin["imu_load_gyro"], rtol=1e-12, atol=1e-14)
