"""Self-checks of the Pinocchio reference plant against hand-derived mechanics."""

from __future__ import annotations

import numpy as np
import pytest

from tests.reference.pinocchio_plant import DEFAULT_PARAMS, PinocchioPlant

SEED = 20250214

#: A non-default parameter set that exercises every term (hook mass, Ixx != Iyy, damping).
ODD_PARAMS = {
    "L1": 1.3,
    "L2": 0.55,
    "L3": 0.9,
    "m_cable1": 0.21,
    "m_cable2": 0.37,
    "m_cable3": 0.08,
    "m_hook": 0.45,
    "m_platform": 3.3,
    "I_platform": (0.071, 0.052, 0.093),
    "m_load": 2.1,
    "g": 9.79,
    "d_joint": (0.3, 0.2, 0.05, 0.4, 0.15, 0.25, 0.1),
}


# --------------------------------------------------------------------------
# Hand-written kinematics (numpy only), used as the independent oracle.
# --------------------------------------------------------------------------
def rx(a: float) -> np.ndarray:
    """Rotation about x by ``a``."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(a: float) -> np.ndarray:
    """Rotation about y by ``a``."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rz(a: float) -> np.ndarray:
    """Rotation about z by ``a``."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def bodies(q: np.ndarray, p: dict) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """Every mass element as ``(mass, COM position, body rotation, inertia about COM)``.

    Implements the stated conventions directly: ``R1 = Rx Ry Rz``, ``R2 = R1 Rx Ry``,
    ``R3 = R2 Rx Ry``, links hanging along their own -z.
    """
    ez = np.array([0.0, 0.0, 1.0])
    r1 = rx(q[0]) @ ry(q[1]) @ rz(q[2])
    r2 = r1 @ rx(q[3]) @ ry(q[4])
    r3 = r2 @ rx(q[5]) @ ry(q[6])
    p2 = -p["L1"] * (r1 @ ez)
    pp = p2 - p["L2"] * (r2 @ ez)
    pl = pp - p["L3"] * (r3 @ ez)

    def rod(m: float, length: float) -> np.ndarray:
        return np.diag([m * length**2 / 12.0, m * length**2 / 12.0, 0.0])

    zero = np.zeros((3, 3))
    return [
        (p["m_cable1"], -0.5 * p["L1"] * (r1 @ ez), r1, rod(p["m_cable1"], p["L1"])),
        (p["m_hook"], p2, r1, zero),
        (p["m_cable2"], p2 - 0.5 * p["L2"] * (r2 @ ez), r2, rod(p["m_cable2"], p["L2"])),
        (p["m_platform"], pp, r2, np.diag(p["I_platform"])),
        (p["m_cable3"], pp - 0.5 * p["L3"] * (r3 @ ez), r3, rod(p["m_cable3"], p["L3"])),
        (p["m_load"], pl, r3, zero),
    ]


def fd_columns(fun, q: np.ndarray, h: float = 1e-6) -> list[tuple[np.ndarray, np.ndarray]]:
    """Central-difference derivative of ``fun(q)`` (a list of arrays) along each q_i."""
    cols = []
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        cols.append([(a - b) / (2 * h) for a, b in zip(fun(q + dq), fun(q - dq))])
    return cols


def vee(s: np.ndarray) -> np.ndarray:
    """Axial vector of (the skew part of) a 3x3 matrix."""
    return 0.5 * np.array([s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1]])


def hand_mass_matrix(q: np.ndarray, p: dict) -> np.ndarray:
    """``M = sum m Jc^T Jc + Jw^T I Jw`` from finite-differenced hand kinematics."""
    q = np.asarray(q, float)
    parts = bodies(q, p)
    cols = fd_columns(lambda x: [a for b in bodies(x, p) for a in (b[1], b[2])], q)
    m_hand = np.zeros((7, 7))
    for k, (mass, _, rot, inertia) in enumerate(parts):
        jc = np.column_stack([cols[i][2 * k] for i in range(7)])
        jw = np.column_stack([vee(rot.T @ cols[i][2 * k + 1]) for i in range(7)])
        m_hand += mass * jc.T @ jc + jw.T @ inertia @ jw
    return m_hand


def hand_potential(q: np.ndarray, p: dict, g_eff: np.ndarray) -> float:
    """``V = -sum m g_eff . c`` (equals ``sum m g z`` for standard gravity)."""
    return -sum(m * float(g_eff @ c) for m, c, _, _ in bodies(q, p))


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random configuration away from the Rx-Ry-Rz gimbal lock, and a velocity."""
    return rng.uniform(-1.0, 1.0, 7), rng.uniform(-2.0, 2.0, 7)


@pytest.fixture(scope="module")
def plant() -> PinocchioPlant:
    return PinocchioPlant()


@pytest.fixture(scope="module", params=["default", "odd"])
def any_plant(request) -> PinocchioPlant:
    return PinocchioPlant(None if request.param == "default" else ODD_PARAMS)


# --------------------------------------------------------------------------
# Conventions: joint ordering, kinematics, Jacobians (item d)
# --------------------------------------------------------------------------
def test_parameters_and_keys():
    assert PinocchioPlant().params == {
        **DEFAULT_PARAMS,
        "I_platform": tuple(DEFAULT_PARAMS["I_platform"]),
        "d_joint": tuple(DEFAULT_PARAMS["d_joint"]),
    }
    with pytest.raises(KeyError):
        PinocchioPlant({"L4": 1.0})


def test_forward_kinematics_joint_order(any_plant):
    """Positions / platform attitude equal Rx(q1)Ry(q2)Rz(q3)Rx(q4)Ry(q5)Rx(q6)Ry(q7) to 1e-14."""
    rng = np.random.default_rng(SEED)
    p = any_plant.params
    for _ in range(10):
        q, _ = random_state(rng)
        parts = bodies(q, p)
        np.testing.assert_allclose(any_plant.platform_position(q), parts[3][1], atol=1e-14)
        np.testing.assert_allclose(any_plant.load_position(q), parts[5][1], atol=1e-14)
        np.testing.assert_allclose(any_plant.platform_rotation(q), parts[3][2], atol=1e-14)


def test_point_jacobians_vs_fd(any_plant):
    rng = np.random.default_rng(SEED + 1)
    for _ in range(5):
        q, _ = random_state(rng)
        jp, jl = any_plant.point_jacobians(q)
        cols = fd_columns(lambda x: [any_plant.platform_position(x), any_plant.load_position(x)], q)
        np.testing.assert_allclose(jp, np.column_stack([c[0] for c in cols]), atol=1e-7)
        np.testing.assert_allclose(jl, np.column_stack([c[1] for c in cols]), atol=1e-7)


def test_body_jacobian_vs_fd(any_plant):
    """Rows of J: v_x, v_y of the platform COM and omega_z, all in R2 (body) axes."""
    rng = np.random.default_rng(SEED + 2)
    p = any_plant.params
    for _ in range(5):
        q, qd = random_state(rng)
        r2 = bodies(q, p)[3][2]
        cols = fd_columns(lambda x: [bodies(x, p)[3][1], bodies(x, p)[3][2]], q)
        jv_body = r2.T @ np.column_stack([c[0] for c in cols])
        jw_body = np.column_stack([vee(r2.T @ c[1]) for c in cols])
        expected = np.vstack([jv_body[:2], jw_body[2:]])
        jac = any_plant.jacobian(q)
        np.testing.assert_allclose(jac, expected, atol=1e-7)
        # Same statement on a velocity: v_body = R2^T d(p)/dt along a random qd.
        h = 1e-6
        v_world = (any_plant.platform_position(q + h * qd) - any_plant.platform_position(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(jac[:2] @ qd, (r2.T @ v_world)[:2], atol=1e-7)


# --------------------------------------------------------------------------
# Dynamics terms against hand mechanics
# --------------------------------------------------------------------------
def test_mass_matrix_vs_hand(any_plant):
    rng = np.random.default_rng(SEED + 3)
    for _ in range(5):
        q, _ = random_state(rng)
        m = any_plant.mass_matrix(q)
        assert np.array_equal(m, m.T)
        np.testing.assert_allclose(m, hand_mass_matrix(q, any_plant.params), atol=1e-8)
        assert np.linalg.eigvalsh(m).min() > 0


@pytest.mark.parametrize("a_susp", [(0.0, 0.0, 0.0), (1.7, -0.8, 2.3)])
def test_gravity_is_gradient_of_hand_potential(any_plant, a_susp):
    """g(q) = dV/dq with V = -sum m g_eff.c and g_eff = (0,0,-g) - a_suspension (1e-8)."""
    rng = np.random.default_rng(SEED + 4)
    g_eff = np.array([0.0, 0.0, -any_plant.params["g"]]) - np.array(a_susp)
    for _ in range(5):
        q, _ = random_state(rng)
        grad = [c[0] for c in fd_columns(lambda x: [np.array(hand_potential(x, any_plant.params, g_eff))], q)]
        np.testing.assert_allclose(any_plant.bias(q, np.zeros(7), a_susp), grad, atol=1e-8)


def test_coriolis_from_christoffel(any_plant):
    """C qd = Mdot qd - 1/2 d(qd^T M qd)/dq (finite differences of M, 1e-7)."""
    rng = np.random.default_rng(SEED + 5)
    h = 1e-6
    for _ in range(5):
        q, qd = random_state(rng)
        m_dot = (any_plant.mass_matrix(q + h * qd) - any_plant.mass_matrix(q - h * qd)) / (2 * h)
        grad = np.array([qd @ c[0] @ qd for c in fd_columns(lambda x: [any_plant.mass_matrix(x)], q, h)])
        expected = m_dot @ qd - 0.5 * grad
        got = any_plant.bias(q, qd) - any_plant.bias(q, np.zeros(7))
        np.testing.assert_allclose(got, expected, atol=1e-7 * max(1.0, np.abs(expected).max()))


def test_energy_vs_hand(any_plant):
    rng = np.random.default_rng(SEED + 6)
    p = any_plant.params
    for _ in range(5):
        q, qd = random_state(rng)
        potential = hand_potential(q, p, np.array([0.0, 0.0, -p["g"]]))  # exact, no FD
        assert any_plant.energy(q, np.zeros(7)) == pytest.approx(potential, rel=1e-13)
        kinetic = 0.5 * qd @ hand_mass_matrix(q, p) @ qd  # FD-limited, so 1e-8
        assert any_plant.energy(q, qd) - potential == pytest.approx(kinetic, rel=1e-8)


def test_forward_dynamics_vs_hand_generalized_forces(any_plant):
    """qdd = M^-1 (Q - bias) with Q from hand virtual work, incl. damping and a_suspension."""
    rng = np.random.default_rng(SEED + 7)
    p = any_plant.params
    for _ in range(5):
        q, qd = random_state(rng)
        u, fwp, fwl, a_s = (rng.normal(size=3) for _ in range(4))
        parts = bodies(q, p)
        r2 = parts[3][2]
        cols = fd_columns(lambda x: [bodies(x, p)[3][1], bodies(x, p)[5][1], bodies(x, p)[3][2]], q)
        jp = np.column_stack([c[0] for c in cols])
        jl = np.column_stack([c[1] for c in cols])
        wz = np.array([vee(r2.T @ c[2])[2] for c in cols])
        force_world = r2 @ np.array([u[0], u[1], 0.0])  # body-axes force at the platform COM
        gen = jp.T @ (force_world + fwp) + jl.T @ fwl + wz * u[2] - np.array(p["d_joint"]) * qd
        expected = np.linalg.solve(hand_mass_matrix(q, p), gen - any_plant.bias(q, qd, a_s))
        got = any_plant.forward_dynamics(q, qd, u, fwp, fwl, a_s)
        np.testing.assert_allclose(got, expected, atol=1e-6 * max(1.0, np.abs(expected).max()))
        # ABA and the CRBA/RNEA route agree to round-off.
        route = np.linalg.solve(
            any_plant.mass_matrix(q), any_plant.generalized_force(q, qd, u, fwp, fwl) - any_plant.bias(q, qd, a_s)
        )
        np.testing.assert_allclose(got, route, rtol=1e-10, atol=1e-10)


def test_power_balance(any_plant):
    """dE/dt = qd . (J^T u + Jp^T Fp + Jl^T Fl - D qd) along the flow (1e-7 relative)."""
    rng = np.random.default_rng(SEED + 8)
    for _ in range(5):
        q, qd = random_state(rng)
        u, fwp, fwl = (rng.normal(size=3) for _ in range(3))
        qdd = any_plant.forward_dynamics(q, qd, u, fwp, fwl)
        de_dq = np.array([c[0] for c in fd_columns(lambda x, v=qd: [np.array(any_plant.energy(x, v))], q)])
        e_dot = de_dq @ qd + (any_plant.mass_matrix(q) @ qd) @ qdd
        power = qd @ any_plant.generalized_force(q, qd, u, fwp, fwl)
        assert e_dot == pytest.approx(power, rel=1e-7, abs=1e-7)


# --------------------------------------------------------------------------
# (a) energy conservation of simulate
# --------------------------------------------------------------------------
def test_simulate_energy_conservation(plant):
    q0 = np.array([0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15])
    t, q, qd = plant.simulate(q0, np.zeros(7), 5.0, 0.01)
    assert t.shape == (501,) and q.shape == (501, 7) and qd.shape == (501, 7)
    assert t[-1] == pytest.approx(5.0)
    np.testing.assert_array_equal(q[0], q0)
    energy = np.array([plant.energy(a, b) for a, b in zip(q, qd)])
    drift = np.max(np.abs(energy - energy[0])) / abs(energy[0])
    assert drift < 1e-9
    # The motion is not trivial: the chain swings by more than 0.1 rad somewhere.
    assert np.abs(q - q0).max() > 0.1


def test_simulate_with_damping_loses_energy():
    plant = PinocchioPlant({"d_joint": (0.2,) * 7})
    q0 = np.array([0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15])
    _, q, qd = plant.simulate(q0, np.zeros(7), 1.0, 0.1, rtol=1e-9, atol=1e-9)
    energy = np.array([plant.energy(a, b) for a, b in zip(q, qd)])
    assert np.all(np.diff(energy) < 0)


# --------------------------------------------------------------------------
# (b) textbook limits of the linearization at q = 0
# --------------------------------------------------------------------------
def linearized_omega2(plant: PinocchioPlant, h: float = 1e-5) -> np.ndarray:
    """Sorted eigenvalues of M^-1 K at q = 0, K by central differences of bias(q, 0)."""
    k = np.column_stack([c[0] for c in fd_columns(lambda x: [plant.bias(x, np.zeros(7))], np.zeros(7), h)])
    k = 0.5 * (k + k.T)
    return np.sort(np.linalg.eigvals(np.linalg.solve(plant.mass_matrix(np.zeros(7)), k)).real)


def test_textbook_triple_pendulum():
    """Massless cables, three equal point masses m at equal spacing L.

    Absolute angles phi: T = m L^2/2 phid^T A phid with A = [[3,2,1],[2,2,1],[1,1,1]] and
    V = m g L/2 phi^T diag(3,2,1) phi, so with lambda = w^2 L / g:
    det(diag(3,2,1) - lambda A) = -(lambda^3 - 9 lambda^2 + 18 lambda - 6) = 0
    (the classical result). Both swing planes give the same three roots; the yaw q3
    (platform Izz only) has zero stiffness.
    """
    length, mass, g = 0.6, 1.3, 9.81
    plant = PinocchioPlant(
        {
            "L1": length,
            "L2": length,
            "L3": length,
            "m_cable1": 0.0,
            "m_cable2": 0.0,
            "m_cable3": 0.0,
            "m_hook": mass,
            "m_platform": mass,
            "m_load": mass,
            "I_platform": (0.0, 0.0, 0.05),
            "g": g,
        }
    )
    lam = np.sort(np.roots([1.0, -9.0, 18.0, -6.0]).real)
    expected = np.sort(np.concatenate([[0.0], lam, lam]) * g / length)
    got = linearized_omega2(plant)
    assert abs(got[0]) < 1e-8 * expected[-1]
    np.testing.assert_allclose(got[1:], expected[1:], rtol=1e-8)


@pytest.mark.parametrize("which", ["default", "odd"])
def test_textbook_compound_pendulum_locked_chain(which):
    """All joints but one swing joint locked at 0: one rigid compound pendulum.

    Its small-oscillation frequency is w^2 = m g d / I_pivot, with m d = sum m_i d_i the
    first moment of mass below the pivot and I_pivot the moment of inertia about the
    pivot axis (parallel-axis theorem for the rods; the platform adds I_xx for the q1
    swing about x, I_yy for the q2 swing about y). Locking the other joints keeps only
    the diagonal entries of M and K of the free joint, exactly (1e-8 relative).
    """
    p = dict(DEFAULT_PARAMS) if which == "default" else dict(ODD_PARAMS)
    plant = PinocchioPlant(p)
    k = np.column_stack([c[0] for c in fd_columns(lambda x: [plant.bias(x, np.zeros(7))], np.zeros(7), 1e-5)])
    m = plant.mass_matrix(np.zeros(7))
    ls = [p["L1"], p["L1"] + p["L2"], p["L1"] + p["L2"] + p["L3"]]
    masses_d = [
        (p["m_cable1"], ls[0] / 2),
        (p["m_hook"], ls[0]),
        (p["m_cable2"], ls[0] + p["L2"] / 2),
        (p["m_platform"], ls[1]),
        (p["m_cable3"], ls[1] + p["L3"] / 2),
        (p["m_load"], ls[2]),
    ]
    m_gd = p["g"] * sum(mi * di for mi, di in masses_d)
    rods = sum(p[f"m_cable{n}"] * p[f"L{n}"] ** 2 / 12 for n in (1, 2, 3))
    i_points = sum(mi * di**2 for mi, di in masses_d) + rods
    for joint, i_plat in ((0, p["I_platform"][0]), (1, p["I_platform"][1])):
        assert m[joint, joint] == pytest.approx(i_points + i_plat, rel=1e-13)
        assert k[joint, joint] / m[joint, joint] == pytest.approx(m_gd / (i_points + i_plat), rel=1e-8)


@pytest.mark.parametrize("which", ["default", "odd"])
def test_planar_compound_triple_pendulum(which):
    """Hand-derived small-oscillation model of the compound triple pendulum, each plane.

    With absolute in-plane angles phi_k, a point at distance s below joint k moves
    horizontally by sum_{j<k} L_j phi_j + s phi_k and its height rises by
    (sum_{j<k} L_j phi_j^2 + s phi_k^2)/2, giving M_abs = sum m a a^T + I_c e_k e_k^T and
    K_abs = g sum m diag(a). The x-plane uses I_xx of the platform, the y-plane I_yy;
    the yaw mode has zero stiffness. Eigenvalues are coordinate-invariant.
    """
    params = dict(DEFAULT_PARAMS) if which == "default" else dict(ODD_PARAMS)
    ls = [params["L1"], params["L2"], params["L3"]]

    def plane(i_platform: float) -> np.ndarray:
        elems = []  # (mass, link index, distance below its joint, inertia about COM)
        for k, (mc, ln) in enumerate(zip(("m_cable1", "m_cable2", "m_cable3"), ls)):
            elems.append((params[mc], k, ln / 2, params[mc] * ln**2 / 12))
        elems += [
            (params["m_hook"], 0, ls[0], 0.0),
            (params["m_platform"], 1, ls[1], i_platform),
            (params["m_load"], 2, ls[2], 0.0),
        ]
        m_abs, k_abs = np.zeros((3, 3)), np.zeros((3, 3))
        for mass, k, s, ic in elems:
            a = np.array([ls[0], ls[1], ls[2]][:k] + [s] + [0.0] * (2 - k))
            m_abs += mass * np.outer(a, a)
            m_abs[k, k] += ic
            k_abs += params["g"] * mass * np.diag(a)
        return np.linalg.eigvals(np.linalg.solve(m_abs, k_abs)).real

    expected = np.sort(np.concatenate([[0.0], plane(params["I_platform"][0]), plane(params["I_platform"][1])]))
    got = linearized_omega2(PinocchioPlant(params))
    assert abs(got[0]) < 1e-8 * expected[-1]
    np.testing.assert_allclose(got[1:], expected[1:], rtol=1e-8)


# --------------------------------------------------------------------------
# (c) equilibrium at rest, (e) static wind equilibrium
# --------------------------------------------------------------------------
def test_rest_is_equilibrium(any_plant):
    qdd = any_plant.forward_dynamics(np.zeros(7), np.zeros(7))
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    np.testing.assert_allclose(any_plant.bias(np.zeros(7), np.zeros(7)), 0.0, atol=1e-12)


def test_free_fall_is_weightless(any_plant):
    """a_suspension = (0, 0, -g): g_eff = 0, so a resting chain stays at rest anywhere."""
    rng = np.random.default_rng(SEED + 9)
    q, _ = random_state(rng)
    qdd = any_plant.forward_dynamics(q, np.zeros(7), a_suspension=(0.0, 0.0, -any_plant.params["g"]))
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)


@pytest.mark.parametrize("axis", ["x", "y"])
@pytest.mark.parametrize("where", ["platform", "load", "both"])
def test_static_wind_equilibrium(any_plant, axis, where):
    """Constant horizontal wind: hand statics give the tilt of every link.

    Cutting below link k, the link carries the horizontal force H_k applied at/below its
    end and the weight W_k g hanging from its end, plus its own weight at mid-length, so
    tan(phi_k) = H_k / (g (W_k + m_cable_k / 2)), phi_k the absolute tilt toward the force.
    Then g(q*) = Jp^T F_p + Jl^T F_l (generalized force balance) and qdd(q*, 0) = 0.
    """
    p = any_plant.params
    force = 6.5
    f_p = force if where in ("platform", "both") else 0.0
    f_l = (0.7 * force) if where in ("load", "both") else 0.0
    m1, m2, m3 = p["m_cable1"], p["m_cable2"], p["m_cable3"]
    w3 = p["m_load"]
    w2 = p["m_platform"] + m3 + w3
    w1 = p["m_hook"] + m2 + w2
    phi = np.arctan(
        np.array(
            [
                (f_p + f_l) / (p["g"] * (w1 + m1 / 2)),
                (f_p + f_l) / (p["g"] * (w2 + m2 / 2)),
                f_l / (p["g"] * (w3 + m3 / 2)),
            ]
        )
    )
    rel = np.diff(np.concatenate([[0.0], phi]))  # relative joint angles
    q_star = np.zeros(7)
    f_vec = np.zeros(3)
    if axis == "x":  # Ry(theta) tilts -z toward -x: theta = -phi
        q_star[[1, 4, 6]] = -rel
        f_vec[0] = 1.0
    else:  # Rx(theta) tilts -z toward +y: theta = +phi
        q_star[[0, 3, 5]] = rel
        f_vec[1] = 1.0
    jp, jl = any_plant.point_jacobians(q_star)
    residual = any_plant.bias(q_star, np.zeros(7)) - (jp.T @ (f_p * f_vec) + jl.T @ (f_l * f_vec))
    np.testing.assert_allclose(residual, 0.0, atol=1e-12 * force * 10)
    qdd = any_plant.forward_dynamics(q_star, np.zeros(7), F_wind_platform=f_p * f_vec, F_wind_load=f_l * f_vec)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-11)
    # Platform thrust in the body frame that cancels the wind gives back the hanging rest:
    # at q = 0 the body axes are world axes, so u = (-F, 0, 0) balances F_wind_platform.
    if where == "platform" and axis == "x":
        qdd0 = any_plant.forward_dynamics(np.zeros(7), np.zeros(7), u=(-force, 0.0, 0.0), F_wind_platform=force * f_vec)
        np.testing.assert_allclose(qdd0, 0.0, atol=1e-12)


def hand_suspension_force(q, qd, qdd, p, g_eff, u, f_platform, f_load) -> np.ndarray:
    """Newton's second law of the hand kinematics: ``sum m (g_eff - c'') + R2 [F_x, F_y, 0] + winds``.

    Each centre of mass's acceleration ``c'' = Jc qdd + d2c[qd, qd]`` by central differences of the hand
    positions: the first along ``qdd`` (a step of 1e-5 rad), the second along ``qd`` (steps of 4e-4 and
    2e-4 rad, Richardson-extrapolated: fourth order).
    """
    q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))

    def coms(x):
        return [b[1] for b in bodies(x, p)]

    e1 = 1e-5 / np.abs(qdd).max()
    e2 = 4e-4 / np.abs(qd).max()
    c0 = coms(q)
    c1p, c1m = coms(q + e1 * qdd), coms(q - e1 * qdd)

    def second(e):
        return [(a - 2.0 * b + c) / e**2 for a, b, c in zip(coms(q + e * qd), c0, coms(q - e * qd))]

    d2 = [(4.0 * half - full) / 3.0 for half, full in zip(second(e2 / 2), second(e2))]
    force = np.asarray(f_platform, float) + np.asarray(f_load, float)
    force = force + bodies(q, p)[3][2] @ np.array([u[0], u[1], 0.0])  # the thrust, platform axes R2
    for k, (mass, *_) in enumerate(bodies(q, p)):
        acc = (c1p[k] - c1m[k]) / (2 * e1) + d2[k]
        force = force + mass * (g_eff - acc)
    return force


@pytest.mark.parametrize("k", range(5))
def test_suspension_force_is_newtons_law_of_the_hand_kinematics(any_plant, k):
    """RNEA's reaction at the suspension joint (``suspension_force``) equals the hand-derived Newton-Euler
    of the whole chain at the same ``qdd`` (ABA's), thrust, torque, wind and a moving suspension point
    included: relative error <= 2e-7 (the differences' truncation and rounding; measured 5.5e-8)."""
    rng = np.random.default_rng(SEED + 100 + k)
    q, qd = random_state(rng)
    u, fp, fl, a = rng.normal(0.0, 4.0, 3), rng.normal(0.0, 2.0, 3), rng.normal(0.0, 1.0, 3), rng.normal(0.0, 1.5, 3)
    got = any_plant.suspension_force(q, qd, u, fp, fl, a)
    qdd = any_plant.forward_dynamics(q, qd, u, fp, fl, a)
    g_eff = np.array([0.0, 0.0, -any_plant.params["g"]]) - a
    want = hand_suspension_force(q, qd, qdd, any_plant.params, g_eff, u, fp, fl)
    assert np.linalg.norm(got - want) <= 2e-7 * np.linalg.norm(want), (got, want)


def test_suspension_force_at_rest_is_the_weight(any_plant):
    p = any_plant.params
    m_total = sum(p[k] for k in ("m_cable1", "m_cable2", "m_cable3", "m_hook", "m_platform", "m_load"))
    np.testing.assert_allclose(
        any_plant.suspension_force(np.zeros(7), np.zeros(7)), [0.0, 0.0, -m_total * p["g"]], rtol=1e-14, atol=1e-13
    )
