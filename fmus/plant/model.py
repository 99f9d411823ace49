"""Symbolic model of the spherical triple pendulum: the single source of truth for the plant.

Conventions (documented in the README as well):

* World frame z up, gravity ``(0, 0, -g)``, suspension point at the origin; every link hangs
  along ``-z`` of its own frame.
* Joint 1 at the origin, ``R1 = Rx(q1) Ry(q2) Rz(q3)``.  Link 1: uniform slender rod
  (``L1``, ``m_cable1``), point mass ``m_hook`` at its end (joint 2).
* Joint 2, ``R2 = R1 Rx(q4) Ry(q5)``.  Link 2: rod (``L2``, ``m_cable2``) ending at the platform
  centre of mass; the platform (``m_platform``, principal inertia ``I_platform`` in R2 axes) is
  rigidly attached to link 2, so R2 is the platform frame and ``q3`` its yaw.
* Joint 3 at the platform centre of mass, ``R3 = R2 Rx(q6) Ry(q7)``.  Link 3: rod
  (``L3``, ``m_cable3``) ending at the point load ``m_load``.
* A slender rod has inertia ``m L^2 / 12`` about its transverse axes and 0 about its axis.
* Generalised forces: ``tau = J^T u + Jp^T F_wind_platform + Jl^T F_wind_load - D qd``, with
  ``u = [F_x, F_y, tau_z]`` in the platform body frame and ``J`` mapping ``qd`` to the
  platform's body-frame ``[v_x, v_y, omega_z]``.  A suspension-point acceleration
  ``a_suspension`` enters as the effective gravity ``g_eff = (0, 0, -g) - a_suspension``.
* The mechanical port: the force the cable exerts on the suspension point (on the crane), world
  axes, from Newton's second law of the whole hanging system,
  ``F_suspension = sum_i m_i (g_eff - rdd_i) + R2 [F_x, F_y, 0] + F_wind_platform + F_wind_load``
  over every body's centre of mass (rods at their midpoints), ``rdd_i = Jv_i qdd + dJv_i/dt qd``
  relative to the suspension point; ``tau_z`` adds no net force.  At rest it is
  ``(0, 0, -m_total g)``.

The equations of motion ``M(q) qdd + h(q, qd) = tau`` with ``h = C(q, qd) qd + g(q)`` are
assembled by projecting each body's Newton-Euler equations on its partial velocities
(Kane's method): ``M = sum m Jv^T Jv + Jw^T I Jw`` and
``h = sum m Jv^T (dJv/dt qd - g_eff) + Jw^T (I dJw/dt qd + w x I w)``, with angular
velocities and their Jacobians in body axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from fmus.plant.contract import N_Q  # the number of joints, defined once with the FMU's contract

__all__ = [
    "N_Q",
    "PARAMETER_NAMES",
    "PlantSymbols",
    "PlantExpressions",
    "derive",
    "generated_functions",
]


#: Order of the model parameter vector ``p`` used by every generated function.
PARAMETER_NAMES = (
    "L1",
    "L2",
    "L3",
    "m_cable1",
    "m_cable2",
    "m_cable3",
    "m_hook",
    "m_platform",
    "I_platform[1]",
    "I_platform[2]",
    "I_platform[3]",
    "m_load",
)


def _rx(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@dataclass(frozen=True)
class PlantSymbols:
    """The symbols the model is written in (inputs of the generated functions)."""

    q: tuple
    qd: tuple
    qdd: tuple
    p: tuple
    g_eff: tuple
    g: sp.Symbol
    u: tuple  # the wrench [F_x, F_y, tau_z], platform body axes
    F_wind_platform: tuple  # world axes
    F_wind_load: tuple  # world axes

    @classmethod
    def make(cls) -> "PlantSymbols":
        q = sp.symbols("q1:8", real=True)
        qd = sp.symbols("qd1:8", real=True)
        qdd = sp.symbols("qdd1:8", real=True)
        p = sp.symbols(
            "L1 L2 L3 m_cable1 m_cable2 m_cable3 m_hook m_platform I_px I_py I_pz m_load",
            positive=True,
        )
        g_eff = sp.symbols("g_eff_x g_eff_y g_eff_z", real=True)
        u = sp.symbols("F_x F_y tau_z", real=True)
        fwp = sp.symbols("F_wind_platform_x F_wind_platform_y F_wind_platform_z", real=True)
        fwl = sp.symbols("F_wind_load_x F_wind_load_y F_wind_load_z", real=True)
        return cls(q, qd, qdd, p, g_eff, sp.Symbol("g", positive=True), u, fwp, fwl)


@dataclass(frozen=True)
class _Body:
    mass: sp.Expr
    position: sp.Matrix  # world axes, relative to the suspension point
    inertia: sp.Matrix | None  # about the COM, in the body frame (None: point mass)
    omega: sp.Matrix | None  # angular velocity in the body frame
    bias: sp.Matrix  # velocity-product part of the COM's acceleration (world axes)


@dataclass(frozen=True)
class PlantExpressions:
    """Every quantity of the model as sympy expressions of :class:`PlantSymbols`."""

    symbols: PlantSymbols
    M: sp.Matrix  # 7x7 mass matrix
    h: sp.Matrix  # 7 bias forces C(q, qd) qd + g(q), gravity g_eff
    h_frames: sp.Matrix  # the same h with each COM's velocity products through the frames
    J: sp.Matrix  # 3x7 wrench Jacobian (platform body vx, vy, wz)
    Jp: sp.Matrix  # 3x7 translational Jacobian of the platform COM, world axes
    Jl: sp.Matrix  # 3x7 translational Jacobian of the load, world axes
    p_joint2: sp.Matrix  # hook position
    p_platform: sp.Matrix
    p_load: sp.Matrix
    euler_platform: sp.Matrix  # roll, pitch, yaw (R2 = Rz(yaw) Ry(pitch) Rx(roll))
    R_platform: sp.Matrix  # R2, row-major
    R_load: sp.Matrix  # R3, row-major
    v_platform_body: sp.Matrix  # platform COM velocity in platform axes
    omega_platform_body: sp.Matrix
    imu_load_gyro: sp.Matrix  # load angular rate in load axes (R3)
    imu_load_acc: sp.Matrix  # load specific force in load axes, needs qdd
    imu_load_acc_frames: sp.Matrix  # the same with the load's velocity products through the frames
    energy: sp.Matrix  # [kinetic, potential, total], potential with (0, 0, -g)
    F_suspension: sp.Matrix  # force of the cable on the suspension point, world axes, needs qdd
    momentum: sp.Matrix  # linear momentum relative to the suspension point, world axes
    K_rest: sp.Matrix  # 7x7 stiffness dg/dq at q = 0 with gravity (0, 0, -g)
    M_rest: sp.Matrix  # 7x7 mass matrix at q = 0


def _jac(vec: sp.Matrix, xs) -> sp.Matrix:
    return vec.jacobian(sp.Matrix(xs))


def _frame_bias(R: sp.Matrix, omega: sp.Matrix, q, qdv: sp.Matrix) -> sp.Matrix:
    """Velocity-product part of d2/dt2 (R ez) for a frame R with body angular velocity ``omega``:
    R (omega x (omega x ez) + alpha x ez), alpha = d omega/dq qd (the part of d omega/dt without
    qdd).  Exactly the qdd-free part of the second derivative, in far fewer operations than
    differentiating the positions twice."""
    ez = sp.Matrix([0, 0, 1])
    alpha = _jac(omega, q) * qdv
    return R * (omega.cross(omega.cross(ez)) + alpha.cross(ez))


def derive() -> PlantExpressions:
    """Derive the plant's equations of motion and outputs symbolically.

    Returns
    -------
    PlantExpressions
        Unsimplified sympy expressions (common subexpressions are shared by the code
        generator, so nothing is expanded here).

    Examples
    --------
    >>> ex = derive()            # doctest: +SKIP
    >>> ex.M.shape
    (7, 7)
    """
    s = PlantSymbols.make()
    q, qd = s.q, s.qd
    L1, L2, L3, mc1, mc2, mc3, mh, mp, ipx, ipy, ipz, ml = s.p
    ez = sp.Matrix([0, 0, 1])
    ex_, ey_ = sp.Matrix([1, 0, 0]), sp.Matrix([0, 1, 0])

    R1 = _rx(q[0]) * _ry(q[1]) * _rz(q[2])
    R12 = _rx(q[3]) * _ry(q[4])
    R23 = _rx(q[5]) * _ry(q[6])
    R2 = R1 * R12
    R3 = R2 * R23

    # Body-frame angular velocities, built joint by joint (exact, linear in qd).
    w1 = (_ry(q[1]) * _rz(q[2])).T * ex_ * qd[0] + _rz(q[2]).T * ey_ * qd[1] + ez * qd[2]
    w2 = R12.T * w1 + _ry(q[4]).T * ex_ * qd[3] + ey_ * qd[4]
    w3 = R23.T * w2 + _ry(q[6]).T * ex_ * qd[5] + ey_ * qd[6]

    p_j2 = -L1 * R1 * ez
    p_pl = p_j2 - L2 * R2 * ez
    p_ld = p_pl - L3 * R3 * ez

    # The velocity products of each COM's acceleration, from those of the frames' z axes (every
    # position above is a sum of -L R ez terms).
    qdv = sp.Matrix(qd)
    b1, b2, b3 = (_frame_bias(R, w, q, qdv) for R, w in ((R1, w1), (R2, w2), (R3, w3)))
    a_j2 = -L1 * b1
    a_pl = a_j2 - L2 * b2

    def rod(m, length):
        return sp.diag(m * length**2 / 12, m * length**2 / 12, 0)

    bodies = [
        _Body(mc1, -L1 / 2 * R1 * ez, rod(mc1, L1), w1, -L1 / 2 * b1),
        _Body(mh, p_j2, None, None, a_j2),
        _Body(mc2, p_j2 - L2 / 2 * R2 * ez, rod(mc2, L2), w2, a_j2 - L2 / 2 * b2),
        _Body(mp, p_pl, sp.diag(ipx, ipy, ipz), w2, a_pl),
        _Body(mc3, p_pl - L3 / 2 * R3 * ez, rod(mc3, L3), w3, a_pl - L3 / 2 * b3),
        _Body(ml, p_ld, None, None, a_pl - L3 * b3),
    ]

    g_eff = sp.Matrix(s.g_eff)
    M = sp.zeros(N_Q, N_Q)
    h = sp.zeros(N_Q, 1)
    h_frames = sp.zeros(N_Q, 1)
    kinetic = sp.Integer(0)
    potential = sp.Integer(0)
    mJ = sp.zeros(3, N_Q)  # sum m Jv: qd -> the linear momentum relative to the suspension point
    m_bias = sp.zeros(3, 1)  # sum m dJv/dt qd
    for b in bodies:
        Jv = _jac(b.position, q)
        mJ += b.mass * Jv
        m_bias += b.mass * b.bias
        v = Jv * qdv
        a_bias = _jac(v, q) * qdv  # dJv/dt qd
        M += b.mass * Jv.T * Jv
        h += b.mass * Jv.T * (a_bias - g_eff)
        h_frames += b.mass * Jv.T * (b.bias - g_eff)
        kinetic += b.mass * (v.T * v)[0] / 2
        potential += b.mass * s.g * b.position[2]
        if b.inertia is not None:
            Jw = _jac(b.omega, qd)
            alpha_bias = _jac(b.omega, q) * qdv  # dJw/dt qd (body axes)
            Iw = b.inertia * b.omega
            M += Jw.T * b.inertia * Jw
            rot = Jw.T * (b.inertia * alpha_bias + b.omega.cross(Iw))
            h += rot
            h_frames += rot
            kinetic += (b.omega.T * Iw)[0] / 2

    Jp = _jac(p_pl, q)
    Jl = _jac(p_ld, q)
    v_pl_body = R2.T * (Jp * qdv)
    Jv_body = R2.T * Jp
    Jw2 = _jac(w2, qd)
    J = sp.Matrix([Jv_body.row(0), Jv_body.row(1), Jw2.row(2)])

    roll = sp.atan2(R2[2, 1], R2[2, 2])
    pitch = sp.atan2(-R2[2, 0], sp.sqrt(R2[0, 0] ** 2 + R2[1, 0] ** 2))
    yaw = sp.atan2(R2[1, 0], R2[0, 0])

    qddv = sp.Matrix(s.qdd)
    m_total = sum((b.mass for b in bodies), sp.Integer(0))
    thrust = R2 * sp.Matrix([s.u[0], s.u[1], 0])
    F_susp = m_total * g_eff - (mJ * qddv + m_bias) + thrust + sp.Matrix(s.F_wind_platform) + sp.Matrix(s.F_wind_load)
    a_load = Jl * qddv + _jac(Jl * qdv, q) * qdv
    imu_acc = R3.T * (a_load - g_eff)
    imu_acc_frames = R3.T * (Jl * qddv + bodies[-1].bias - g_eff)

    at_rest = {**{qi: 0 for qi in q}, **{v: 0 for v in qd}}
    gravity_only = {s.g_eff[0]: 0, s.g_eff[1]: 0, s.g_eff[2]: -s.g}
    g_of_q = h.subs({v: 0 for v in qd}).subs(gravity_only)
    K_rest = _jac(g_of_q, q).subs(at_rest)
    M_rest = M.subs(at_rest)

    return PlantExpressions(
        symbols=s,
        M=M,
        h=h,
        h_frames=h_frames,
        J=J,
        Jp=Jp,
        Jl=Jl,
        p_joint2=p_j2,
        p_platform=p_pl,
        p_load=p_ld,
        euler_platform=sp.Matrix([roll, pitch, yaw]),
        R_platform=sp.Matrix(list(R2)),
        R_load=sp.Matrix(list(R3)),
        v_platform_body=v_pl_body,
        omega_platform_body=w2,
        imu_load_gyro=w3,
        imu_load_acc=imu_acc,
        imu_load_acc_frames=imu_acc_frames,
        energy=sp.Matrix([kinetic, potential, kinetic + potential]),
        F_suspension=F_susp,
        momentum=mJ * qdv,
        K_rest=K_rest,
        M_rest=M_rest,
    )


def generated_functions(ex: PlantExpressions):
    """The flat functions generated from the model, in the code generator's format.

    Each entry is ``(name, doc, inputs, outputs)`` where ``inputs`` is a list of
    ``(argument, symbols)`` and ``outputs`` a list of ``(argument, expressions)``; arrays are
    flat and row-major.
    """
    s = ex.symbols
    q = ("q", list(s.q))
    qd = ("qd", list(s.qd))
    p = ("p", list(s.p))
    ge = ("g_eff", list(s.g_eff))
    forces = [("u", list(s.u)), ("F_wind_platform", list(s.F_wind_platform)), ("F_wind_load", list(s.F_wind_load))]
    flat = lambda m: list(m)  # noqa: E731  (sympy Matrix iterates row-major)
    return [
        (
            "dynamics",
            "M (7x7), bias h = C qd + g (7), J (3x7), Jp (3x7), Jl (3x7)",
            [q, qd, p, ge],
            [("M", flat(ex.M)), ("h", flat(ex.h_frames)), ("J", flat(ex.J)), ("Jp", flat(ex.Jp)), ("Jl", flat(ex.Jl))],
        ),
        ("mass_matrix", "M (7x7)", [q, p], [("M", flat(ex.M))]),
        ("bias", "h = C(q, qd) qd + g(q) with gravity g_eff (7)", [q, qd, p, ge], [("h", flat(ex.h_frames))]),
        ("jacobian", "J (3x7): qd -> platform body-frame [v_x, v_y, omega_z]", [q, p], [("J", flat(ex.J))]),
        (
            "point_jacobians",
            "Jp, Jl (3x7 each): world-axes velocity of platform COM, load",
            [q, p],
            [("Jp", flat(ex.Jp)), ("Jl", flat(ex.Jl))],
        ),
        (
            "kinematics",
            "positions of hook, platform, load (world); platform roll/pitch/yaw; platform body "
            "velocity and angular velocity; load gyro (load axes); R2 and R3 row-major",
            [q, qd, p],
            [
                ("p_joint2", flat(ex.p_joint2)),
                ("p_platform", flat(ex.p_platform)),
                ("p_load", flat(ex.p_load)),
                ("euler_platform", flat(ex.euler_platform)),
                ("v_platform_body", flat(ex.v_platform_body)),
                ("omega_platform_body", flat(ex.omega_platform_body)),
                ("imu_load_gyro", flat(ex.imu_load_gyro)),
                ("R_platform", flat(ex.R_platform)),
                ("R_load", flat(ex.R_load)),
            ],
        ),
        (
            "load_imu_acc",
            "load specific force in load axes (3), from q, qd, qdd and g_eff",
            [q, qd, ("qdd", list(s.qdd)), p, ge],
            [("acc", flat(ex.imu_load_acc_frames))],
        ),
        (
            "energy",
            "kinetic, potential, total mechanical energy (gravity (0, 0, -g))",
            [q, qd, p, ("gravity", [s.g])],
            [("E", flat(ex.energy))],
        ),
        (
            "suspension_force",
            "force of the cable on the suspension point, world axes (3), from q, qd, qdd, g_eff and the "
            "forces on the platform and the load (the plant FMU's F_suspension)",
            [q, qd, ("qdd", list(s.qdd)), p, ge, *forces],
            [("F_suspension", flat(ex.F_suspension))],
        ),
        (
            "momentum",
            "linear momentum of the hanging system relative to the suspension point, world axes (3)",
            [q, qd, p],
            [("P", flat(ex.momentum))],
        ),
        (
            "step_outputs",
            "the plant FMU's outputs after a step in one pass: p_platform, euler_platform, "
            "v_platform_body, imu_load_gyro, imu_load_acc (as load_imu_acc), E_total",
            [q, qd, ("qdd", list(s.qdd)), p, ge, ("gravity", [s.g])],
            [
                ("p_platform", flat(ex.p_platform)),
                ("euler_platform", flat(ex.euler_platform)),
                ("v_platform_body", flat(ex.v_platform_body)),
                ("imu_load_gyro", flat(ex.imu_load_gyro)),
                ("acc", flat(ex.imu_load_acc_frames)),
                ("E_total", [ex.energy[2]]),
            ],
        ),
        (
            "rest_modes",
            "exact M and stiffness K = dg/dq at q = 0 (7x7 each), gravity g",
            [p, ("gravity", [s.g])],
            [("M0", flat(ex.M_rest)), ("K0", flat(ex.K_rest))],
        ),
    ]
