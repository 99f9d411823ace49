"""Symbolic process and measurement models of the estimator's EKFs, cut from the plant's model.

There is no second model: both EKFs start from :func:`fmus.plant.model.derive`.

* **Platform-only EKF** (paper eqs 26-31): state ``x = [q1..q5, qd1..qd5, L1]``.  The load is
  removed by setting ``m_cable3 = m_load = 0`` in the plant's expressions, which makes the
  first five rows and columns of ``M`` and the first five entries of ``h`` independent of
  ``q6, q7, qd6, qd7`` (checked in :func:`derive`); those are kept.  The cable length ``L1``
  is a state (``dL1/dt = 0``, eq 27).  The estimator may lump the load into the platform's
  mass parameter (a point mass at the platform's centre of mass, where cable 3 is attached):
  that is a numerical choice of the C glue, not of this model.
* **Full EKF** (the paper's future work): state ``x = [q1..q7, qd1..qd7, L1]`` with the plant's
  complete ``M``, ``h`` and ``J``; the process model's ``M, h, J`` are the plant's generated
  ``plant_model_dynamics`` (``p[0] = L1``), so only its Jacobian is generated here.

**The state Jacobian** ``F = df/dx`` is exact and avoids differentiating ``M^-1``: with the
residual ``r(x, qdd, u) = M(q, L1) qdd + h(q, qd, L1) - J(q, L1)^T u``, which vanishes along
the dynamics, the implicit function theorem gives ``dqdd/dx = -M^-1 dr/dx`` with ``qdd`` held
at its value.  ``dr/dx`` (``n_q x n_x``) is generated here; the glue solves with the Cholesky
factor of ``M`` it already has.  Differentiating the plant's unexpanded expressions with
sympy's ``diff`` takes minutes (its cache is bounded, and shared subtrees are differentiated
again every time they occur), so :func:`jacobian` differentiates the expression graph in
forward mode with one memo per node: every distinct subexpression is differentiated once, and
the result shares structure with the original, which the code generator's common-
subexpression elimination then exploits.

**Measurement models** ``z = [v_x, v_y, v_z, roll, pitch, yaw]`` (eq 29; platform body-frame
velocity and ``R2 = Rz(yaw) Ry(pitch) Rx(roll)``) and, for the full EKF, the load IMU
``[specific force (3), gyro (3)]`` in load axes.  The specific force depends on ``qdd``: its
Jacobian is generated as ``dz/dx`` at fixed ``qdd`` plus ``dz/dqdd``, combined in C with
``dqdd/dx``.  Gravity is ``(0, 0, -g)``: the estimator knows no suspension-point acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from fmus.plant import model as plant

__all__ = [
    "N_Q_PLATFORM",
    "N_Q_FULL",
    "PLATFORM_PARAMETER_NAMES",
    "FULL_PARAMETER_NAMES",
    "EstimatorExpressions",
    "derive",
    "generated_functions",
    "jacobian",
]

N_Q_PLATFORM = 5
N_Q_FULL = plant.N_Q

#: Order of ``p`` in the platform-only functions (the plant's order, without L1, L3,
#: m_cable3 and m_load).
PLATFORM_PARAMETER_NAMES = (
    "L2",
    "m_cable1",
    "m_cable2",
    "m_hook",
    "m_platform",
    "I_platform[1]",
    "I_platform[2]",
    "I_platform[3]",
)
#: Order of ``p`` in the full functions (the plant's order without L1, which is a state).
FULL_PARAMETER_NAMES = plant.PARAMETER_NAMES[1:]


def jacobian(exprs, variables) -> sp.Matrix:
    """Exact Jacobian of ``exprs`` with respect to ``variables`` by memoized forward mode.

    Each distinct node of the expression graph is differentiated once (sympy's ``diff``
    differentiates a shared subtree again at every occurrence).  Supported nodes: numbers,
    symbols, ``Add``, ``Mul``, ``Pow`` and functions that implement ``fdiff`` (``sin``,
    ``cos``, ``atan2``, ...).

    Parameters
    ----------
    exprs : sequence of sympy expressions
    variables : sequence of sympy symbols

    Returns
    -------
    sympy.Matrix
        ``len(exprs) x len(variables)``.

    Examples
    --------
    >>> x, y = sp.symbols("x y")
    >>> jacobian([sp.sin(x * y), x**2], [x, y])
    Matrix([
    [y*cos(x*y), x*cos(x*y)],
    [       2*x,          0]])
    """
    index = {v: i for i, v in enumerate(variables)}
    memo: dict = {}

    def grad(e):
        """Sparse gradient of ``e``: {variable index: derivative}."""
        hit = memo.get(e)
        if hit is not None:
            return hit
        if e.is_Symbol:
            out = {index[e]: sp.Integer(1)} if e in index else {}
        elif e.is_Number or e.is_NumberSymbol:
            out = {}
        elif e.is_Add:
            out = {}
            for a in e.args:
                for k, d in grad(a).items():
                    out.setdefault(k, []).append(d)
            out = {k: sp.Add(*ds) for k, ds in out.items()}
        elif e.is_Mul:
            out = {}
            args = e.args
            for i, a in enumerate(args):
                ga = grad(a)
                if not ga:
                    continue
                rest = sp.Mul(*(args[:i] + args[i + 1 :]))
                for k, d in ga.items():
                    out.setdefault(k, []).append(rest * d)
            out = {k: sp.Add(*ds) for k, ds in out.items()}
        elif e.is_Pow:
            base, ex = e.args
            if ex.free_symbols & index.keys():
                raise NotImplementedError(f"variable exponent in {e}")
            outer = ex * base ** (ex - 1)
            out = {k: outer * d for k, d in grad(base).items()}
        elif isinstance(e, sp.Function):
            out = {}
            for i, a in enumerate(e.args):
                ga = grad(a)
                if not ga:
                    continue
                outer = e.fdiff(i + 1)
                for k, d in ga.items():
                    out.setdefault(k, []).append(outer * d)
            out = {k: sp.Add(*ds) for k, ds in out.items()}
        else:
            raise NotImplementedError(f"cannot differentiate {type(e).__name__}: {e}")
        memo[e] = out
        return out

    rows = []
    for e in exprs:
        g = grad(sp.sympify(e))
        rows.append([g.get(i, sp.Integer(0)) for i in range(len(variables))])
    return sp.Matrix(rows)


@dataclass(frozen=True)
class EstimatorExpressions:
    """The estimator's models as sympy expressions (symbols are the plant's)."""

    plant: plant.PlantExpressions
    u: tuple  # (F_x, F_y, tau_z)
    # platform-only EKF
    x_platform: tuple  # q1..q5, qd1..qd5, L1
    p_platform: tuple
    M_platform: sp.Matrix  # 5x5
    h_platform: sp.Matrix  # 5
    J_platform: sp.Matrix  # 3x5
    dr_platform: sp.Matrix  # 5x11 d(M qdd + h - J^T u)/dx
    z_platform: sp.Matrix  # 6: v_body, roll, pitch, yaw
    H_platform: sp.Matrix  # 6x11
    omega_platform: sp.Matrix  # platform body angular velocity
    # full EKF
    x_full: tuple  # q1..q7, qd1..qd7, L1
    p_full: tuple
    dr_full: sp.Matrix  # 7x15
    z_full: sp.Matrix  # 12: v_body, roll, pitch, yaw, load acc (3), load gyro (3)
    Hx_full: sp.Matrix  # 12x15 at fixed qdd
    Hacc_qdd: sp.Matrix  # 3x7: d(load acc)/dqdd


def derive() -> EstimatorExpressions:
    """Cut the estimator's models from the plant's symbolic model.

    Examples
    --------
    >>> ex = derive()            # doctest: +SKIP
    >>> ex.dr_platform.shape     # doctest: +SKIP
    (5, 11)
    """
    ex = plant.derive()
    s = ex.symbols
    L1, L2, L3, mc1, mc2, mc3, mh, mp, ipx, ipy, ipz, ml = s.p
    g = s.g
    u = sp.symbols("F_x F_y tau_z", real=True)
    uv = sp.Matrix(u)
    gravity = {s.g_eff[0]: 0, s.g_eff[1]: 0, s.g_eff[2]: -g}
    n = N_Q_PLATFORM

    # Platform only: the load's bodies vanish with their masses.
    no_load = {mc3: 0, ml: 0, **gravity}
    M5 = ex.M[:n, :n].xreplace(no_load)
    h5 = ex.h_frames[:n, :].xreplace(no_load)
    J5 = ex.J[:, :n]
    load_coords = set(s.q[n:]) | set(s.qd[n:]) | {L3}
    leaked = [e for e in list(M5) + list(h5) + list(J5) if e.free_symbols & load_coords]
    if leaked:
        raise RuntimeError("the platform-only model still depends on the load's coordinates")
    x5 = tuple(s.q[:n]) + tuple(s.qd[:n]) + (L1,)
    r5 = M5 * sp.Matrix(s.qdd[:n]) + h5 - J5.T * uv
    euler = ex.euler_platform
    z5 = sp.Matrix(list(ex.v_platform_body) + list(euler))
    if any(e.free_symbols & load_coords for e in z5):
        raise RuntimeError("the platform measurement depends on the load's coordinates")

    # Full: the plant's complete model, L1 a state.
    x7 = tuple(s.q) + tuple(s.qd) + (L1,)
    h7 = ex.h_frames.xreplace(gravity)
    r7 = ex.M * sp.Matrix(s.qdd) + h7 - ex.J.T * uv
    acc = ex.imu_load_acc_frames.xreplace(gravity)
    z7 = sp.Matrix(list(z5) + list(acc) + list(ex.imu_load_gyro))

    return EstimatorExpressions(
        plant=ex,
        u=u,
        x_platform=x5,
        p_platform=(L2, mc1, mc2, mh, mp, ipx, ipy, ipz),
        M_platform=M5,
        h_platform=h5,
        J_platform=J5,
        dr_platform=jacobian(list(r5), x5),
        z_platform=z5,
        H_platform=jacobian(list(z5), x5),
        omega_platform=ex.omega_platform_body,
        x_full=x7,
        p_full=(L2, L3, mc1, mc2, mc3, mh, mp, ipx, ipy, ipz, ml),
        dr_full=jacobian(list(r7), x7),
        z_full=z7,
        Hx_full=jacobian(list(z7), x7),
        Hacc_qdd=jacobian(list(acc), s.qdd),
    )


def generated_functions(ex: EstimatorExpressions):
    """The flat functions generated for the estimator (format of :mod:`fmus.codegen`)."""
    s = ex.plant.symbols
    flat = lambda m: list(m)  # noqa: E731  (sympy Matrix iterates row-major)
    x5 = ("x", list(ex.x_platform))
    p5 = ("p", list(ex.p_platform))
    x7 = ("x", list(ex.x_full))
    p7 = ("p", list(ex.p_full))
    u = ("u", list(ex.u))
    grav = ("gravity", [s.g])
    return [
        (
            "platform_dynamics",
            "platform-only model (no load): M (5x5), bias h = C qd + g (5), J (3x5)",
            [x5, p5, grav],
            [("M", flat(ex.M_platform)), ("h", flat(ex.h_platform)), ("J", flat(ex.J_platform))],
        ),
        (
            "platform_residual_jacobian",
            "platform-only: dr/dx (5x11) of r = M qdd + h - J^T u at the given qdd (dqdd/dx = -M^-1 dr/dx)",
            [x5, ("qdd", list(s.qdd[:N_Q_PLATFORM])), u, p5, grav],
            [("dr", flat(ex.dr_platform))],
        ),
        (
            "platform_measurement",
            "z = [v_x, v_y, v_z (platform axes), roll, pitch, yaw] (6), H = dz/dx (6x11), "
            "platform body angular velocity (3), R2 row-major (9)",
            [x5, p5],
            [
                ("z", flat(ex.z_platform)),
                ("H", flat(ex.H_platform)),
                ("omega_platform_body", flat(ex.omega_platform)),
                ("R_platform", flat(ex.plant.R_platform)),
            ],
        ),
        (
            "platform_frame",
            "platform body angular velocity (3) and R2 row-major (9) alone (platform_measurement's)",
            [x5],
            [("omega_platform_body", flat(ex.omega_platform)), ("R_platform", flat(ex.plant.R_platform))],
        ),
        (
            "full_residual_jacobian",
            "full model: dr/dx (7x15) of r = M qdd + h - J^T u at the given qdd",
            [x7, ("qdd", list(s.qdd)), u, p7, grav],
            [("dr", flat(ex.dr_full))],
        ),
        (
            "full_measurement",
            "z = [v_body (3), roll, pitch, yaw, load specific force (3), load gyro (3)] (12), "
            "Hx = dz/dx at fixed qdd (12x15), Hacc_qdd = d(load specific force)/dqdd (3x7)",
            [x7, ("qdd", list(s.qdd)), p7, grav],
            [("z", flat(ex.z_full)), ("Hx", flat(ex.Hx_full)), ("Hacc_qdd", flat(ex.Hacc_qdd))],
        ),
    ]
