"""Verification of the thrust allocation solver (fmus/actuator/allocation.c).

References (all independent of the C code):
  * stage 1, mode 0: scipy.optimize.lsq_linear (method="bvls") on W A F ~ W u;
    exact gradient (KKT) conditions checked on the C result.
  * stage 1, mode 1: scipy.optimize.linprog (HiGHS) for s* = max s.
  * stage 2: quadprog (Goldfarb-Idnani dual active set, exact for a strictly
    convex QP) on the optimal face (variables whose stage-1 reduced gradient /
    LP reduced cost is nonzero are fixed at their bound -- they are at that
    bound in *every* stage-1 optimum),
    and a second formulation: scipy's BVLS on the penalized system
    [I; rho E] F ~ [0; rho e] (rho = 1e6).  Plus an LP certificate of the
    stage-2 KKT conditions of the C solution.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
import quadprog
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, lsq_linear

from fmus.actuator import alloc_ctypes as ac

A_P = np.array([[1, 1, -0.5, -0.5, -0.5, -0.5], [0, 0, 0.86, 0.86, -0.86, -0.86], [0.4, -0.4, 0.4, -0.4, -0.4, 0.4]])
A_O_PRINTED = np.array(
    [  # eq. (35) as printed; A_o is its transpose
        [0.56, -0.56, 0.60, 0.17, -0.17, -0.3],
        [-0.81, 0, 0.59, 0.23, 0, 0.3],
        [-0.56, -0.56, -0.60, -0.17, -0.17, 0.3],
        [0, 0.81, -0.59, 0, -0.23, -0.3],
        [-0.56, 0.56, 0.60, -0.17, 0.17, -0.3],
        [0.81, 0, 0.59, -0.23, 0, 0.3],
        [0.56, 0.56, -0.60, 0.17, 0.17, 0.3],
        [0, -0.81, -0.59, 0, 0.23, -0.3],
    ]
)
POLY = (-0.05252, 1.399, -13.69, 107.2, 979.5)
FMAX_CHOICES = (9.0, 20.0, 60.0, 120.0)
N_RANDOM = 300  # per (configuration, mode): 1200 cases in total
OBJ_RTOL = 1e-6  # objective agreement with scipy, relative to max(1, f)
EQ_TOL = 1e-9  # equality when attainable, relative to max(1, |u|)


# ---------------------------------------------------------------- helpers
def quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def row_basis(Aw):
    """Orthonormal basis E of the row space of Aw and the map t -> e."""
    if Aw.size == 0:
        return np.zeros((0, Aw.shape[1])), lambda t: np.zeros(0)
    U, s, Vt = np.linalg.svd(Aw)
    r = int(np.sum(s > 1e-10 * s[0])) if s.size and s[0] > 0 else 0
    return Vt[:r], (lambda t: (U[:, :r].T @ t) / s[:r])


def ref_stage2_face(Aw, t, ub, at_lower, at_upper):
    """min ||F||^2, A F = t, 0 <= F <= ub, with the optimal-face variables fixed
    (at_lower / at_upper masks from the stage-1 reference), solved by quadprog's
    dual active-set method, which terminates at the exact optimum of a strictly
    convex QP (an iterative NLP solver such as SLSQP may stop early: scipy
    1.17's SLSQP reports success 9 % above the optimum on one omni8 case).
    Returns (x, converged): converged is False when quadprog finds the face
    inconsistent or returns a point violating A x = t (then x is no reference)."""
    n = Aw.shape[1]
    x = np.zeros(n)
    x[at_upper] = ub
    fr = ~(at_lower | at_upper)
    tol = 1e-8 * (1 + np.abs(t).max())
    if not fr.any():
        return x, bool(np.abs(Aw @ x - t).max() <= tol)
    Af = Aw[:, fr]
    tt = t - Aw[:, ~fr] @ x[~fr]
    E, emap = row_basis(Af)
    if E.shape[0] == 0:
        return x, bool(np.abs(Aw @ x - t).max() <= tol)
    e = emap(tt)
    nf = int(fr.sum())
    # quadprog: min 1/2 z'Gz - a'z  s.t.  C'z >= b, the first meq rows equalities
    # (the box widened by 1e-12 ub: t_ref lies on the attainable set's boundary
    # when saturated, and its rounding must not make the face empty)
    slack = 1e-12 * ub
    C = np.hstack([E.T, np.eye(nf), -np.eye(nf)])
    b = np.r_[e, -slack * np.ones(nf), -(ub + slack) * np.ones(nf)]
    try:
        z = quadprog.solve_qp(np.eye(nf), np.zeros(nf), C, b, E.shape[0])[0]
    except ValueError:  # "constraints are inconsistent"
        return x, False
    x[fr] = np.clip(z, 0, ub)
    return x, bool(np.abs(z - x[fr]).max() <= 1e-9 * (1 + ub) and np.abs(Aw @ x - t).max() <= tol)


def ref_stage2_penalty(Aw, t, ub, rho=1e6):
    """Second formulation: bounded LS  ||[I; rho E] F - [0; rho e]||."""
    n = Aw.shape[1]
    E, emap = row_basis(Aw)
    M = np.vstack([np.eye(n), rho * E])
    b = np.r_[np.zeros(n), rho * emap(t)]
    return quiet(lsq_linear, M, b, bounds=(0, ub), method="bvls", tol=1e-15, max_iter=5000).x


def stage2_certificate(Aw, F, ub, eps):
    """LP feasibility of the KKT conditions of min ||F||^2, A F = A F, box:
    exists nu with E_j.nu = F_j (free j), <= 0 (F_j = 0), >= ub (F_j = ub),
    all to within eps.  Exact certificate of (eps-)optimality."""
    E, _ = row_basis(Aw)
    r = E.shape[0]
    if r == 0:
        return bool(np.all(F == 0))
    rows, rhs = [], []
    for j in range(Aw.shape[1]):
        c = E[:, j]
        if F[j] == 0.0:
            rows.append(c)
            rhs.append(eps)
        elif F[j] == ub:
            rows.append(-c)
            rhs.append(-ub + eps)
        else:
            rows.append(c)
            rhs.append(F[j] + eps)
            rows.append(-c)
            rhs.append(-F[j] + eps)
    res = quiet(
        linprog, np.zeros(r), A_ub=np.array(rows), b_ub=np.array(rhs), bounds=[(None, None)] * r, method="highs"
    )
    return res.status == 0


def lp_scale_ref(Aw, u, ub):
    """max s s.t. Aw F = s u, 0 <= F <= ub, 0 <= s <= 1 (HiGHS)."""
    n = Aw.shape[1]
    c = np.r_[np.zeros(n), -1.0]
    res = quiet(linprog, c, A_eq=np.c_[Aw, -u], b_eq=np.zeros(len(u)), bounds=[(0, ub)] * n + [(0, 1)], method="highs")
    assert res.status == 0
    return res


def make_cases(kind, n_cases, seed):
    rng = np.random.default_rng(seed)
    A = A_P if kind == "planar6" else A_O_PRINTED.T
    m, n = A.shape
    out = []
    for _ in range(n_cases):
        Fmax = float(rng.choice(FMAX_CHOICES))
        ok = np.ones(n, dtype=int)
        r = rng.random()
        if r > 0.35:
            nf = int(rng.integers(1, n - 1)) if r < 0.97 else n
            ok[rng.choice(n, nf, replace=False)] = 0
        attainable = False
        k = rng.random()
        if k < 0.3:  # attainable by construction
            F0 = rng.uniform(0, Fmax, n)
            F0[rng.random(n) < 0.25] = 0.0
            F0[rng.random(n) < 0.2] = Fmax  # faces / vertices of the zonotope
            u = A @ (F0 * ok)
            attainable = True
        else:
            scale = Fmax * (rng.uniform(0.02, 0.3) if k < 0.45 else rng.uniform(0.3, 6.0))
            if kind == "planar6":
                u = rng.normal(size=3) * np.array([1, 1, 0.4]) * scale
            elif rng.random() < 0.8:  # the paper's use: [Fx Fy 0 0 0 tz]
                u = np.zeros(6)
                u[[0, 1, 5]] = rng.normal(size=3) * np.array([1, 1, 0.4]) * scale
            else:  # general 6-D wrench
                u = rng.normal(size=6) * np.array([1, 1, 1, 0.4, 0.4, 0.4]) * scale
        out.append((Fmax, ok, u, attainable))
    return out


def cfg_for(lib, kind, Fmax, mode):
    return lib.planar6(Fmax, mode) if kind == "planar6" else lib.omni8(Fmax, mode)


def solve_ok(lib, cfg, u, ok):
    rc, F, ur, sat, info = lib.solve(cfg, u, ok)
    assert rc == ac.OK, (rc, u, ok)
    return F, ur, sat, info


def check_hard_constraints(cfg, F, ur, ok, Fmax):
    A = cfg.matrix
    assert np.all(np.isfinite(F))
    assert np.all(F >= 0.0) and np.all(F <= Fmax), F  # exact, no tolerance
    assert np.all(F[np.asarray(ok) == 0] == 0.0)  # failed: exactly 0
    np.testing.assert_allclose(ur, A @ F, rtol=0, atol=1e-12 * (1 + Fmax))


# ------------------------------------------------------------- build / config
def test_library_builds_with_strict_flags(alloc_lib):
    assert "-Werror" in ac.CFLAGS and "-Wpedantic" in ac.CFLAGS
    assert "-std=c99" in ac.CFLAGS
    assert alloc_lib.path.exists()


def test_configurations_match_paper(alloc_lib):
    p = alloc_lib.planar6()
    o = alloc_lib.omni8(0.0)  # <= 0 selects the 20 N default
    np.testing.assert_array_equal(p.matrix, A_P)
    np.testing.assert_array_equal(o.matrix, A_O_PRINTED.T)
    assert p.F_max == 20.0 and o.F_max == 20.0
    np.testing.assert_array_equal(p.weights, [1, 1, 2.5])
    np.testing.assert_array_equal(o.weights, [1, 1, 100, 250, 250, 2.5])
    assert p.held_mask == 0 and o.held_mask == 0b11100
    assert alloc_lib.check(p) == ac.OK and alloc_lib.check(o) == ac.OK


def test_omni8_row_ordering_is_force_then_torque():
    """Rows of A_o taken as [Fx Fy Fz tx ty tz]: the first three entries of
    each column are unit thrust directions d, the last three are r x d with
    the rotor r in the z = 0 plane, 45 deg apart, |r| ~ 0.38 m."""
    for i, col in enumerate(A_O_PRINTED):
        d, tau = col[:3], col[3:]
        assert abs(np.linalg.norm(d) - 1) < 0.01
        M = np.array([[0, d[2]], [-d[2], 0], [d[1], -d[0]]])  # r x d, r_z = 0
        rxy = np.linalg.lstsq(M, tau, rcond=None)[0]
        assert np.abs(M @ rxy - tau).max() < 0.01
        assert 0.37 < np.linalg.norm(rxy) < 0.40
        az = np.degrees(np.arctan2(rxy[1], rxy[0])) % 360
        assert abs(((az - 45 * (i + 1)) + 180) % 360 - 180) < 1.0
    # the swapped reading [tau; F] would give torque columns of norm ~0.38
    # and force columns of norm ~1 -- not physically a thrust direction
    assert np.allclose(A_O_PRINTED.sum(axis=0), 0)  # symmetric design


# ---------------------------------------------------- random cases vs scipy
def new_stats():
    return dict(
        cases=0,
        saturated=0,
        attainable_by_construction=0,
        worst_gap1=0.0,
        worst_gap2_qp=0.0,
        worst_gap2_penalty=0.0,
        worst_eq_resid=0.0,
        worst_s_gap=0.0,
        max_iter1=0,
        max_iter2=0,
        qp_not_converged=0,
    )


def check_against_scipy(lib, cfg, u, ok, attainable, st_):
    """Solve one case with the C code and verify it against the scipy
    references (see module docstring); accumulates statistics in st_."""
    mode, Fmax = cfg.mode, cfg.F_max
    F, ur, sat, info = solve_ok(lib, cfg, u, ok)
    check_hard_constraints(cfg, F, ur, ok, Fmax)
    A, w = cfg.matrix, cfg.weights
    work = np.asarray(ok) == 1
    Aw, Fw = A[:, work], F[work]
    umax = max(1.0, np.abs(u).max())
    st_["cases"] += 1
    st_["saturated"] += sat
    st_["attainable_by_construction"] += attainable
    st_["max_iter1"] = max(st_["max_iter1"], info["iter_stage1"])
    st_["max_iter2"] = max(st_["max_iter2"], info["iter_stage2"])
    if attainable:
        assert sat == 0, (u, ok, ur)
    if sat == 0:
        res = np.abs(ur - u).max() / umax
        assert res <= EQ_TOL, (res, u, ok)
        st_["worst_eq_resid"] = max(st_["worst_eq_resid"], res)

    # ---- stage 1 and the optimal face
    if Aw.shape[1] == 0:
        assert np.all(F == 0) and sat == int(np.any(u != 0))
        return
    if mode == ac.MODE_WEIGHTED:
        C, d = w[:, None] * Aw, w * u
        ref = quiet(lsq_linear, C, d, bounds=(0, Fmax), method="bvls", tol=1e-14, max_iter=2000)
        f1_ref = float(np.sum((C @ ref.x - d) ** 2))
        f1 = float(np.sum((w * (ur - u)) ** 2))
        gap1 = abs(f1 - f1_ref) / max(1.0, f1_ref)
        assert gap1 <= OBJ_RTOL, (f1, f1_ref, u, ok)
        assert f1 <= f1_ref + 1e-9 * max(1.0, f1_ref)  # never worse
        st_["worst_gap1"] = max(st_["worst_gap1"], gap1)
        if f1_ref > 1e-6:
            assert sat == 1
        # exact KKT of stage 1 at the returned F (it is stage-1 optimal)
        g = C.T @ (C @ Fw - d)
        gtol = 1e-9 * np.abs(C).max() * (np.linalg.norm(d) + np.abs(C).max() * Fw.sum() + 1)
        near = 1e-12 * Fmax
        lo, up = Fw <= near, Fw >= Fmax - near
        free = ~(lo | up)
        assert np.all(np.abs(g[free]) <= gtol)
        assert np.all(g[lo] >= -gtol) and np.all(g[up] <= gtol)
        # optimal face from the *reference* gradient
        g_ref = C.T @ (C @ ref.x - d)
        at_lo, at_up = g_ref > gtol * 10, g_ref < -gtol * 10
        t_ref = Aw @ ref.x
    else:
        lp = lp_scale_ref(Aw, u, Fmax)
        s_ref = lp.x[-1]
        s = info["scale"]
        assert 0.0 <= s <= 1.0
        assert abs(s - s_ref) <= OBJ_RTOL, (s, s_ref, u, ok)
        st_["worst_s_gap"] = max(st_["worst_s_gap"], abs(s - s_ref))
        np.testing.assert_allclose(ur, s * u, rtol=0, atol=EQ_TOL * umax)
        assert sat == int(np.abs(u - s * u).max() > ac.SAT_TOL * umax)
        if s_ref < 1 - 1e-6:
            assert sat == 1
        mt = 1e-9 * (1 + np.abs(u).max())
        at_lo = lp.lower.marginals[:-1] > mt
        at_up = lp.upper.marginals[:-1] < -mt
        t_ref = s_ref * u

    # ---- stage 2
    f2 = float(Fw @ Fw)
    x_s, conv = ref_stage2_face(Aw, t_ref, Fmax, at_lo, at_up)
    x_p = ref_stage2_penalty(Aw, Aw @ Fw, Fmax)
    st_["qp_not_converged"] += int(not conv)
    refs = [("penalty", x_p)] + ([("qp", x_s)] if conv else [])
    for name, x in refs:
        f2_ref = float(x @ x)
        gap2 = abs(f2 - f2_ref) / max(1.0, f2)
        assert gap2 <= OBJ_RTOL, (name, f2, f2_ref, u, ok, Fmax)
        key = "worst_gap2_" + name
        st_[key] = max(st_[key], gap2)
    assert stage2_certificate(Aw, Fw, Fmax, 1e-9 * (1 + Fmax)), (u, ok)


@pytest.mark.parametrize("mode", [ac.MODE_WEIGHTED, ac.MODE_DIRECTION], ids=["weighted", "direction"])
@pytest.mark.parametrize("kind", ["planar6", "omni8"])
def test_random_against_scipy(alloc_lib, alloc_stats, kind, mode):
    seed = {"planar6": 11, "omni8": 23}[kind] + 100 * mode
    st_ = new_stats()
    for Fmax, ok, u, attainable in make_cases(kind, N_RANDOM, seed):
        cfg = cfg_for(alloc_lib, kind, Fmax, mode)
        check_against_scipy(alloc_lib, cfg, u, ok, attainable, st_)
    alloc_stats[f"{kind}/{'weighted' if mode == 0 else 'direction'}"] = st_


def test_random_general_matrices_against_scipy(alloc_lib, alloc_stats):
    """Any A up to the fixed maximum size (6 x 16), random weights, with
    duplicated, opposite and zero columns and integer (degenerate) entries."""
    rng = np.random.default_rng(77)
    st_ = new_stats()
    for _ in range(200):
        m, n = int(rng.integers(1, 7)), int(rng.integers(1, 17))
        A = rng.normal(size=(m, n))
        r = rng.random()
        if r < 0.15 and n > 1:
            A[:, rng.integers(n)] = A[:, rng.integers(n)]
        elif r < 0.25:
            A[:, rng.integers(n)] = 0.0
        elif r < 0.35 and n > 1:
            A[:, rng.integers(n)] = -A[:, rng.integers(n)]
        elif r < 0.5:
            A = np.round(A)
        cfg = alloc_lib.planar6()
        cfg.matrix = A
        cfg.F_max = float(rng.choice(FMAX_CHOICES))
        cfg.mode = int(rng.integers(0, 2))
        for k in range(m):
            cfg.weight[k] = float(10 ** rng.uniform(-1.5, 1.5))
        ok = (rng.random(n) > 0.25).astype(int)
        attainable = rng.random() < 0.35
        if attainable:
            F0 = rng.uniform(0, cfg.F_max, n)
            F0[rng.random(n) < 0.3] = rng.choice([0.0, cfg.F_max])
            u = A @ (F0 * ok)
        else:
            u = rng.normal(size=m) * cfg.F_max * rng.uniform(0.05, 8)
        check_against_scipy(alloc_lib, cfg, u, ok, attainable, st_)
    alloc_stats["general m<=6 x n<=16"] = st_


# ------------------------------------------------------------ rotor failures
def test_fig12_motors_2_and_6_failed_redistribute(alloc_lib):
    cfg = alloc_lib.planar6(20.0)
    ok = [1, 0, 1, 1, 1, 0]
    assert alloc_lib.span_ok(cfg) == 1
    assert alloc_lib.span_ok(cfg, ok) == 1
    rng = np.random.default_rng(5)
    for _ in range(50):
        u = rng.normal(size=3) * [4, 4, 0.8]
        F0, _, sat0, _ = solve_ok(alloc_lib, cfg, u, None)
        F, ur, sat, _ = solve_ok(alloc_lib, cfg, u, ok)
        assert sat0 == 0 and sat == 0
        assert F[1] == 0.0 and F[5] == 0.0
        np.testing.assert_allclose(ur, u, atol=1e-9)
        # redistribution: the remaining motors carry the load, at more cost
        assert F @ F >= F0 @ F0 - 1e-12
    # a wrench that needs motors 2 and 6 nominally is still realized
    u = np.array([2.0, -3.0, -1.5])
    F0, *_ = solve_ok(alloc_lib, cfg, u, None)
    assert F0[1] > 0 and F0[5] > 0
    F, ur, sat, _ = solve_ok(alloc_lib, cfg, u, ok)
    assert sat == 0 and np.allclose(ur, u, atol=1e-9)
    assert F[[0, 2, 3, 4]].sum() > F0[[0, 2, 3, 4]].sum()


def test_motors_1_and_2_failed_lose_positive_fx(alloc_lib):
    ok = [0, 0, 1, 1, 1, 1]
    for mode in (ac.MODE_WEIGHTED, ac.MODE_DIRECTION):
        cfg = alloc_lib.planar6(20.0, mode)
        assert alloc_lib.span_ok(cfg, ok) == 0
        F, ur, sat, info = solve_ok(alloc_lib, cfg, [5.0, 0.0, 0.0], ok)
        assert sat == 1 and ur[0] <= 1e-12
        assert F[0] == 0.0 and F[1] == 0.0
        if mode == ac.MODE_DIRECTION:
            assert info["scale"] == 0.0 and np.all(F == 0.0)
        # negative F_x is still available
        F, ur, sat, _ = solve_ok(alloc_lib, cfg, [-5.0, 1.0, 0.2], ok)
        assert sat == 0 and np.allclose(ur, [-5.0, 1.0, 0.2], atol=1e-9)
    # the cases named in Section V.E
    cfg = alloc_lib.planar6()
    for i in range(6):  # any single failure keeps span
        ok1 = [1] * 6
        ok1[i] = 0
        assert alloc_lib.span_ok(cfg, ok1) == 1
    # NOTE: the paper says "if both the first and third motors fail, the
    # platform can still ... span the complete 3D space".  With A_p as
    # printed (eq. 8) that is false: columns 2, 4, 5, 6 have no strictly
    # positive null combination (x, y, tau_z rows force a = -2c), and pure
    # +Fx, +Fy, +tau_z are unattainable.  The LP reference agrees.
    ok13 = [0, 1, 0, 1, 1, 1]
    assert alloc_lib.span_ok(cfg, ok13) == 0
    assert span_reference(cfg.matrix, ok13, 0) == 0
    pairs_kept = [
        p
        for p in itertools.combinations(range(1, 7), 2)
        if alloc_lib.span_ok(cfg, [0 if i + 1 in p else 1 for i in range(6)]) == 1
    ]
    assert pairs_kept == [(1, 4), (1, 5), (2, 3), (2, 6), (3, 5), (4, 6)]


def span_reference(A, ok, held_mask):
    """Positive spanning of the commanded subspace by the working columns.
    Full space (held_mask == 0): rank m and a strictly positive null
    combination (LP: max t s.t. A x = 0, t <= x <= 1).  Subspace: +-e_k
    feasibility LPs.  Both independent of the C implementation."""
    Aw = A[:, np.asarray(ok) == 1]
    m, n = Aw.shape
    if n == 0:
        return 0
    if held_mask == 0:
        if np.linalg.matrix_rank(Aw, tol=1e-10) < m:
            return 0
        c = np.r_[np.zeros(n), -1.0]
        A_ub = np.c_[-np.eye(n), np.ones(n)]  # t - x_j <= 0
        res = quiet(
            linprog,
            c,
            A_ub=A_ub,
            b_ub=np.zeros(n),
            A_eq=np.c_[Aw, np.zeros(m)],
            b_eq=np.zeros(m),
            bounds=[(0, 1)] * n + [(None, 1)],
            method="highs",
        )
        return int(res.status == 0 and -res.fun > 1e-9)
    for k in range(m):
        if held_mask >> k & 1:
            continue
        for sgn in (1.0, -1.0):
            e = np.zeros(m)
            e[k] = sgn
            res = quiet(linprog, np.zeros(n), A_eq=Aw, b_eq=e, bounds=[(0, None)] * n, method="highs")
            if res.status != 0:
                return 0
    return 1


def test_span_all_failure_masks_vs_lp(alloc_lib, alloc_stats):
    p, o = alloc_lib.planar6(), alloc_lib.omni8()
    n_span = {}
    for cfg, n in ((p, 6), (o, 8)):
        kept = 0
        for ok in itertools.product((0, 1), repeat=n):
            got = alloc_lib.span_ok(cfg, ok)
            assert got == span_reference(cfg.matrix, ok, cfg.held_mask), ok
            kept += got
        n_span[n] = kept
    # also the full-space property for omni8 (held rows treated as commanded)
    o.held_mask = 0
    for ok in itertools.product((0, 1), repeat=8):
        if sum(ok) >= 7:
            assert alloc_lib.span_ok(o, ok) == span_reference(o.matrix, ok, 0)
    alloc_stats["span masks keeping span"] = {"planar6_of_64": n_span[6], "omni8_of_256": n_span[8]}


# ------------------------------------------------------------------ misc API
def test_errors_and_safe_outputs(alloc_lib):
    cfg = alloc_lib.planar6()
    rc, F, ur, sat, _ = alloc_lib.solve(cfg, [np.nan, 0, 0])
    assert rc == ac.ERR_INPUT and np.all(F == 0) and np.all(ur == 0) and sat == 1
    rc, *_ = alloc_lib.solve(cfg, [np.inf, 0, 0])
    assert rc == ac.ERR_INPUT
    for field, bad in (
        ("F_max", 0.0),
        ("F_max", np.nan),
        ("mode", 2),
        ("n_wrench", 7),
        ("n_motor", 0),
        ("n_motor", 17),
    ):
        c = alloc_lib.planar6()
        setattr(c, field, bad)
        assert alloc_lib.check(c) == ac.ERR_ARG
        assert alloc_lib.solve(c, [1.0, 0, 0])[0] == ac.ERR_ARG
        assert alloc_lib.span_ok(c) == ac.ERR_ARG
    c = alloc_lib.planar6()
    c.weight[2] = 0.0
    assert alloc_lib.check(c) == ac.ERR_ARG
    c.mode = ac.MODE_DIRECTION  # weights unused in mode 1
    assert alloc_lib.check(c) == ac.OK


def test_trivial_cases(alloc_lib):
    for kind in ("planar6", "omni8"):
        for mode in (0, 1):
            cfg = cfg_for(alloc_lib, kind, 20.0, mode)
            m, n = cfg.n_wrench, cfg.n_motor
            F, ur, sat, _ = solve_ok(alloc_lib, cfg, np.zeros(m), None)
            assert np.all(F == 0) and sat == 0
            F, ur, sat, _ = solve_ok(alloc_lib, cfg, np.ones(m), np.zeros(n))
            assert np.all(F == 0) and np.all(ur == 0) and sat == 1


def test_deterministic_bitwise(alloc_lib):
    cfg = alloc_lib.omni8(9.0)
    u = np.array([12.0, -7.0, 0, 0, 0, 2.0])
    first = solve_ok(alloc_lib, cfg, u, [1, 1, 0, 1, 1, 1, 1, 1])
    for _ in range(5):
        again = solve_ok(alloc_lib, cfg, u, [1, 1, 0, 1, 1, 1, 1, 1])
        assert first[0].tobytes() == again[0].tobytes()


def test_yaw_not_dropped_under_saturation(alloc_lib):
    """Default weights: a saturated F_x command still delivers most of the
    commanded yaw; with unit weights the yaw shortfall is larger."""
    cfg = alloc_lib.planar6(20.0)
    u = np.array([45.0, 0.0, 6.0])
    _, ur, sat, _ = solve_ok(alloc_lib, cfg, u, None)
    cfg.weight[2] = 1.0
    _, ur1, sat1, _ = solve_ok(alloc_lib, cfg, u, None)
    assert sat == 1 and sat1 == 1
    assert abs(ur[2] - u[2]) < abs(ur1[2] - u[2])


def test_omni8_held_rows_stay_small(alloc_lib):
    cfg = alloc_lib.omni8(20.0)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(100):
        u = np.zeros(6)
        u[[0, 1, 5]] = rng.normal(size=3) * [80, 80, 20]
        F, ur, sat, _ = solve_ok(alloc_lib, cfg, u, None)
        short = np.linalg.norm((u - ur)[[0, 1, 5]])
        if sat:
            worst = max(worst, np.abs(ur[2:5]).max() / short)
    assert worst < 5e-4
    cfg.mode = ac.MODE_DIRECTION  # mode 1: exactly parallel, held = 0
    F, ur, sat, _ = solve_ok(alloc_lib, cfg, [200.0, 50.0, 0, 0, 0, 10.0], None)
    assert sat == 1 and np.abs(ur[2:5]).max() < 1e-12


# ----------------------------------------------------------------- hypothesis
wrench3 = st.tuples(*[st.floats(-150, 150, allow_nan=False)] * 3)
masks6 = st.lists(st.integers(0, 1), min_size=6, max_size=6)
HYP = settings(
    max_examples=150, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@HYP
@given(u=wrench3, ok=masks6, Fmax=st.sampled_from(FMAX_CHOICES), mode=st.sampled_from([0, 1]))
def test_property_idempotent(alloc_lib, u, ok, Fmax, mode):
    """Re-allocating the realized wrench is exact and reproduces F."""
    cfg = alloc_lib.planar6(Fmax, mode)
    F, ur, sat, _ = solve_ok(alloc_lib, cfg, np.array(u), ok)
    check_hard_constraints(cfg, F, ur, ok, Fmax)
    F2, ur2, sat2, _ = solve_ok(alloc_lib, cfg, ur, ok)
    assert sat2 == 0
    np.testing.assert_allclose(ur2, ur, atol=1e-9 * max(1, np.abs(ur).max()))
    np.testing.assert_allclose(F2, F, atol=1e-7 * Fmax)


@HYP
@given(u=wrench3, ok=masks6, k=st.integers(-3, 3))
def test_property_homogeneous(alloc_lib, u, ok, k):
    """Scaling F_max and u by 2^k scales F by 2^k."""
    c = 2.0**k
    F, *_ = solve_ok(alloc_lib, alloc_lib.planar6(20.0), np.array(u), ok)
    Fc, *_ = solve_ok(alloc_lib, alloc_lib.planar6(20.0 * c), c * np.array(u), ok)
    np.testing.assert_allclose(Fc, c * F, atol=1e-8 * c * 20)


@HYP
@given(u=wrench3, ok=masks6, Fmax=st.sampled_from(FMAX_CHOICES))
def test_property_modes_consistent(alloc_lib, u, ok, Fmax):
    """Mode 0 is optimal for its weighted objective, so it is never worse
    than the direction-preserving result; both agree when attainable."""
    u = np.array(u)
    c0, c1 = alloc_lib.planar6(Fmax, 0), alloc_lib.planar6(Fmax, 1)
    F0, ur0, sat0, _ = solve_ok(alloc_lib, c0, u, ok)
    F1, ur1, sat1, info1 = solve_ok(alloc_lib, c1, u, ok)
    w = c0.weights
    f0 = np.sum((w * (ur0 - u)) ** 2)
    f1 = np.sum((w * (ur1 - u)) ** 2)
    assert f0 <= f1 + 1e-9 * max(1, f1)
    assert sat0 == sat1
    if not sat0:
        np.testing.assert_allclose(F0, F1, atol=1e-7 * Fmax)
    np.testing.assert_allclose(ur1, info1["scale"] * u, atol=1e-9 * max(1, np.abs(u).max()))


@HYP
@given(u=wrench3, ok=masks6, j=st.integers(0, 5))
def test_property_more_failures_never_help(alloc_lib, u, ok, j):
    u = np.array(u)
    cfg = alloc_lib.planar6(20.0)
    w = cfg.weights
    _, ur, *_ = solve_ok(alloc_lib, cfg, u, ok)
    ok2 = list(ok)
    ok2[j] = 0
    _, ur2, *_ = solve_ok(alloc_lib, cfg, u, ok2)
    f, f2 = np.sum((w * (ur - u)) ** 2), np.sum((w * (ur2 - u)) ** 2)
    assert f <= f2 + 1e-9 * max(1, f2)


# ----------------------------------------------------------------- eq. (9)
def test_poly_peak_matches_numpy(alloc_lib, alloc_stats):
    pk = alloc_lib.poly_peak(POLY)
    roots = np.roots(np.polyder(POLY))
    real = sorted(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
    assert abs(pk - real[0]) < 1e-10
    assert abs(pk - 12.96) < 5e-3
    dp = np.polyder(POLY)
    grid = np.linspace(0, pk, 2001)
    assert np.all(np.polyval(dp, grid[:-1]) > 0)  # increasing below
    assert np.polyval(dp, pk + 1e-6) < 0  # falling above
    alloc_stats["eq9 polynomial"] = {
        "F_peak_N": pk,
        "omega_peak": float(np.polyval(POLY, pk)),
        "omega_0": POLY[4],
        "omega_20N": float(np.polyval(POLY, 20.0)),
    }


def test_motor_omega_clamps(alloc_lib):
    pk = alloc_lib.poly_peak(POLY)
    wpk = np.polyval(POLY, pk)
    for F in (0.0, 1.0, 5.0, 9.0, 12.0, pk):
        w, cl = alloc_lib.omega(POLY, F)
        assert cl == 0 and abs(w - np.polyval(POLY, F)) < 1e-9
    for F in (pk + 1e-6, 13.0, 20.0, 60.0, 120.0, np.inf):
        w, cl = alloc_lib.omega(POLY, F)
        assert cl == 1 and abs(w - wpk) < 1e-9
    for F in (-1e-12, -3.0, np.nan, -np.inf):
        w, cl = alloc_lib.omega(POLY, F)
        assert cl == 1 and w == POLY[4]
    ws = [alloc_lib.omega(POLY, F)[0] for F in np.linspace(0, 30, 301)]
    assert np.all(np.diff(ws) >= 0)  # monotone output


def test_poly_peak_generic(alloc_lib):
    assert alloc_lib.poly_peak((0, 0, 1.0, 2.0, 0)) == np.inf  # increasing
    assert alloc_lib.poly_peak((0, 0, -1.0, 4.0, 0)) == pytest.approx(2.0)
    assert alloc_lib.poly_peak((0, 0, 0, -1.0, 5.0)) == 0.0  # decreasing
    p = (-1.0, 0, 0, 32.0, 0)  # 4 (-F^3) + 32 = 0  ->  F = 2
    assert alloc_lib.poly_peak(p) == pytest.approx(2.0, abs=1e-12)
