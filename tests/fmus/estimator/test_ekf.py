"""The EKF's propagation step (fmus/estimator/ekf.c) against the exact discretization of a linear system.

For x' = F x with F constant, P' = F P + P F^T + Q has the exact solution over a step h
    P(h) = Phi P Phi^T + Qd,   Phi = expm(F h),   Qd = integral_0^h expm(F s) Q expm(F^T s) ds,
both from one matrix exponential (Van Loan 1978): expm([[-F, Q], [0, F^T]] h) = [[., E12], [0, Phi^T]]
and Qd = Phi E12. ``ekf_propagate_discrete`` truncates both series after h^3, so its one-step error
is O(h^4); ``ekf_propagate`` integrates the Riccati equation by RK4, which is exact through h^4 for
this linear equation, so its error is O(h^5). Measured (max |P - P_exact| / max |P_exact|, F with
spectral norm 3.3 (n = 11) and 3.8 (n = 15), eigenvalues with real parts from -1.5 to 1.5 and from
-1.8 to 1.7):

=========================  ==========================  ============================
                           n = 11                      n = 15
=========================  ==========================  ============================
discrete, h = 1e-2         7.0e-9                      7.8e-9
discrete, h = 1e-3         7.0e-13 (abs 1.32e-12)      7.9e-13 (abs 1.52e-12)
discrete, order            4.00, 4.00, 4.00            3.99, 4.00, 4.00
RK4 Riccati, h = 1e-2      4.5e-10                     4.0e-10
RK4 Riccati, h = 1e-3      4.4e-15 (abs 8.3e-15)       4.4e-15 (abs 8.4e-15)
RK4 Riccati, order         4.99, 5.00, 4.98            4.99, 4.99, 4.99
=========================  ==========================  ============================

(orders from h = 1e-2 halved three times to 1.25e-3). The bounds below are about twice the
measured errors. Checked on altered copies of ekf.c: h/3 for h/6 in Qd, A Q A^T for 2 A Q A^T,
or A^3/5 for A^3/6 in Phi each make the discrete error O(h^3) (observed orders 2.98-3.00), and
the order test fails.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from scipy.linalg import expm

from fmus.build import twin_library

_DP = ctypes.POINTER(ctypes.c_double)
#: int process(void *ctx, const double *x, double *f, double *F)  (ekf.h: EkfProcess)
_PROCESS = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _DP, _DP, _DP)
#: h halved three times: the observed order of each halving
STEPS = (1e-2, 5e-3, 2.5e-3, 1.25e-3)
#: name -> (order range, bound on max |P - P_exact| at h = 1e-3)
METHODS = {"ekf_propagate_discrete": ((3.7, 4.3), 3e-12), "ekf_propagate": ((4.7, 5.3), 2e-14)}
CASES = pytest.mark.parametrize(("n", "seed"), [(11, 1), (15, 2)], ids=["n11", "n15"])


@pytest.fixture(scope="module")
def ekf() -> ctypes.CDLL:
    lib = ctypes.CDLL(str(twin_library("ekf")))
    for name in METHODS:
        fn = getattr(lib, name)
        fn.argtypes = [
            ctypes.c_int,
            _PROCESS,
            ctypes.c_void_p,
            _DP,
            _DP,
            _DP,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.c_int,
        ]
        fn.restype = ctypes.c_int
    lib.ekf_propagate_discrete_2nd.argtypes = [
        ctypes.c_int,
        ctypes.c_int,
        _PROCESS,
        ctypes.c_void_p,
        _DP,
        _DP,
        _DP,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_int,
        ctypes.c_void_p,
        ctypes.c_int,
    ]
    lib.ekf_propagate_discrete_2nd.restype = ctypes.c_int
    return lib


def _system(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A random F (eigenvalues on both sides of the imaginary axis), SPD P, diagonal Q, x."""
    rng = np.random.default_rng(seed)
    F = 2.0 * rng.normal(size=(n, n)) / np.sqrt(n)
    B = rng.normal(size=(n, n))
    P = B @ B.T / n + 0.1 * np.eye(n)
    return F, P, rng.uniform(0.1, 1.0, n), rng.normal(size=n)


def _step(
    ekf: ctypes.CDLL,
    method: str,
    F: np.ndarray,
    P: np.ndarray,
    q: np.ndarray,
    x: np.ndarray,
    h: float,
    n_sub: int = 1,
    nq: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """x and P after one call of ``method`` with the process f = F x, df/dx = F (``nq``: the
    position count, the first argument of ``ekf_propagate_discrete_2nd``)."""
    n = len(x)
    Fc = np.ascontiguousarray(F, dtype=float)

    @_PROCESS
    def process(ctx, xp, fp, Fp):  # ctx: unused (the C signature)
        np.ctypeslib.as_array(fp, (n,))[:] = Fc @ np.ctypeslib.as_array(xp, (n,))
        if Fp:  # NULL when only f is needed
            np.ctypeslib.as_array(Fp, (n * n,))[:] = Fc.ravel()
        return 0

    x1, P1, qc = x.copy(), np.ascontiguousarray(P, dtype=float).copy(), np.ascontiguousarray(q, dtype=float)
    lead, tail = ((n,), ()) if nq is None else ((nq, n), (None, 1))
    rc = getattr(ekf, method)(
        *lead,
        process,
        None,
        qc.ctypes.data_as(_DP),
        x1.ctypes.data_as(_DP),
        P1.ctypes.data_as(_DP),
        0.0,
        h,
        n_sub,
        *tail,
    )
    assert rc == 0, f"{method} returned {rc}"
    return x1, P1


def _exact(F: np.ndarray, P: np.ndarray, q: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi = expm(F h) and Phi P Phi^T + Qd, from Van Loan's block exponential."""
    n = len(q)
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -F, np.diag(q), F.T
    E = expm(M * h)
    Phi = E[n:, n:].T
    return Phi, Phi @ P @ Phi.T + Phi @ E[:n, n:]


def _rk4(F: np.ndarray, x: np.ndarray, h: float, n_sub: int) -> np.ndarray:
    x = x.copy()
    dt = h / n_sub
    for _ in range(n_sub):
        k1 = F @ x
        k2 = F @ (x + dt / 2 * k1)
        k3 = F @ (x + dt / 2 * k2)
        k4 = F @ (x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@CASES
@pytest.mark.parametrize("method", list(METHODS))
def test_covariance_step_matches_the_exact_discretization(ekf, method, n, seed):
    F, P, q, x = _system(n, seed)
    real = np.linalg.eigvals(F).real
    assert real.min() < -1.0 and real.max() > 1.0  # stable and unstable modes
    (lo, hi), bound = METHODS[method]
    errors = []
    for h in STEPS:
        _, P_exact = _exact(F, P, q, h)
        _, P1 = _step(ekf, method, F, P, q, x, h)
        np.testing.assert_array_equal(P1, P1.T)
        errors.append(np.abs(P1 - P_exact).max() / np.abs(P_exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > lo) & (orders < hi)), (orders, errors)
    _, P_exact = _exact(F, P, q, 1e-3)
    _, P1 = _step(ekf, method, F, P, q, x, 1e-3)
    assert np.abs(P1 - P_exact).max() < bound


@CASES
@pytest.mark.parametrize("n_sub", [1, 2])
def test_state_step_is_rk4_of_the_linear_system(ekf, n, seed, n_sub):
    """x is RK4 of f alone in both methods (bit for bit the same), RK4's arithmetic to rounding,
    and expm(F h) x to within RK4's truncation bound |F h|^5 / 120 exp(|F h|) per substep."""
    F, P, q, x = _system(n, seed)
    h = 1e-2
    x_discrete, _ = _step(ekf, "ekf_propagate_discrete", F, P, q, x, h, n_sub)
    x_riccati, _ = _step(ekf, "ekf_propagate", F, P, q, x, h, n_sub)
    np.testing.assert_array_equal(x_discrete, x_riccati)
    scale = np.abs(x).max()
    assert np.abs(x_discrete - _rk4(F, x, h, n_sub)).max() < 1e-15 * scale  # measured: 0 (the same arithmetic)
    Phi, _ = _exact(F, P, q, h)
    a = np.linalg.norm(F, 2) * h / n_sub  # |F h| of a substep
    gap = np.abs(x_discrete - Phi @ x).max()
    # n_sub local remainders of the Taylor series, each grown by at most exp(|F| h) over the step
    assert 0.0 < gap < n_sub * a**5 / 120 * np.exp(a) * np.exp(a * n_sub) * np.linalg.norm(x)


@pytest.mark.parametrize(("nq", "n", "seed"), [(5, 11, 3), (7, 15, 4), (3, 8, 5)], ids=["nq5", "nq7", "nq3-2const"])
@pytest.mark.parametrize("n_sub", [1, 2])
def test_second_order_propagation_is_the_general_one_bit_for_bit(ekf, nq, n, seed, n_sub):
    """For F = [[0, I, 0], [G], [0]] (positions, rates, constants), ``ekf_propagate_discrete_2nd``
    gives the same x and P as ``ekf_propagate_discrete`` to the last bit; G has some exact zeros
    (as a generated Jacobian has) and non-trivial values everywhere else, also on the constants'
    columns."""
    rng = np.random.default_rng(seed)
    F = np.zeros((n, n))
    F[:nq, nq : 2 * nq] = np.eye(nq)
    F[nq : 2 * nq] = 3.0 * rng.normal(size=(nq, n))
    F[nq : 2 * nq][rng.uniform(size=(nq, n)) < 0.2] = 0.0
    B = rng.normal(size=(n, n))
    P = B @ B.T / n + 0.1 * np.eye(n)
    q, x = rng.uniform(0.1, 1.0, n), rng.normal(size=n)
    q[:nq] = 0.0  # as the EKFs' Q: none on some positions
    for h in (1e-3, 1e-2):
        x_gen, P_gen = _step(ekf, "ekf_propagate_discrete", F, P, q, x, h, n_sub)
        x_2nd, P_2nd = _step(ekf, "ekf_propagate_discrete_2nd", F, P, q, x, h, n_sub, nq=nq)
        np.testing.assert_array_equal(x_2nd, x_gen)
        np.testing.assert_array_equal(P_2nd, P_gen)
        assert np.abs(P_2nd - P).max() > 1e-3 * h  # P did move


class _Transition(ctypes.Structure):
    """ekf.h: EkfTransition (pointers to caller-owned n x n arrays)."""

    _fields_ = [("Phi", _DP), ("Qa", _DP), ("Qb", _DP)]


def test_held_transition_reuses_the_first_jacobian(ekf):
    """With ``held``, refresh = 1 computes the transition from F(x) and applies it as without
    ``held`` (bit for bit); refresh = 0 applies the same transition again without asking for F,
    so P then moves exactly as the general step with the first F would move it, whatever F the
    process would give now."""
    nq, n, h = 5, 11, 1e-3
    rng = np.random.default_rng(6)
    Fs = []
    for _ in range(2):
        F = np.zeros((n, n))
        F[:nq, nq : 2 * nq] = np.eye(nq)
        F[nq : 2 * nq] = 3.0 * rng.normal(size=(nq, n))
        Fs.append(F)
    B = rng.normal(size=(n, n))
    P0 = np.ascontiguousarray(B @ B.T / n + 0.1 * np.eye(n))
    q, x0 = rng.uniform(0.1, 1.0, n), rng.normal(size=n)
    store = [np.zeros(n * n) for _ in range(3)]
    tr = _Transition(*(a.ctypes.data_as(_DP) for a in store))
    calls = {"F": 0}
    current = {"F": Fs[0]}

    @_PROCESS
    def process(ctx, xp, fp, Fp):  # ctx: unused (the C signature)
        np.ctypeslib.as_array(fp, (n,))[:] = current["F"] @ np.ctypeslib.as_array(xp, (n,))
        if Fp:
            calls["F"] += 1
            np.ctypeslib.as_array(Fp, (n * n,))[:] = current["F"].ravel()
        return 0

    def held_step(P, x, refresh):
        P, x = P.copy(), x.copy()
        rc = ekf.ekf_propagate_discrete_2nd(
            nq,
            n,
            process,
            None,
            q.ctypes.data_as(_DP),
            x.ctypes.data_as(_DP),
            P.ctypes.data_as(_DP),
            0.0,
            h,
            1,
            ctypes.byref(tr),
            refresh,
        )
        assert rc == 0
        return P, x

    P1, x1 = held_step(P0, x0, 1)  # refresh: from Fs[0]
    assert calls["F"] == 1
    _, P1_ref = _step(ekf, "ekf_propagate_discrete", Fs[0], P0, q, x0, h)
    np.testing.assert_array_equal(P1, P1_ref)
    current["F"] = Fs[1]  # the process changed; the held step ignores it
    P2, x2 = held_step(P1, x1, 0)
    assert calls["F"] == 1
    _, P2_ref = _step(ekf, "ekf_propagate_discrete", Fs[0], P1, q, x1, h)
    np.testing.assert_array_equal(P2, P2_ref)
    np.testing.assert_array_equal(x2, _step(ekf, "ekf_propagate_discrete", Fs[1], P1, q, x1, h)[0])
    _, P2_new = _step(ekf, "ekf_propagate_discrete", Fs[1], P1, q, x1, h)
    assert np.abs(P2_new - P2).max() > 1e-6  # a refresh would have moved P differently
