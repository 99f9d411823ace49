"""The plant FMU's public contract: its variables, exactly as vendors map to them."""

from __future__ import annotations

from fmus.contract import Contract, Internal, OspGroup, Var

__all__ = ["CONTRACT", "N_Q", "WRENCH", "WIND_INPUTS", "PARAMETER_DEFAULTS"]

#: Number of joints: the size of ``q``, ``qd`` (and of every per-joint parameter).
N_Q = 7
#: The wrench inputs a controller commands, in the platform body frame.
WRENCH = ("F_x", "F_y", "tau_z")
#: The external-force inputs (world axes) by the body they act on.
WIND_INPUTS = {"platform": "F_wind_platform", "load": "F_wind_load"}

_Q_START = (0.0,) * N_Q

CONTRACT = Contract(
    model_identifier="plant",
    model_name="slungload.plant",
    description=(
        "Cable-suspended multirotor platform with a slung load: 7-DoF spherical "
        "triple pendulum (Das et al., T-ASE 2025, eqs 1-4), RK4 integration"
    ),
    variables=(
        # parameters (tunable: a scenario may change them at an event)
        Var(
            "L1",
            "Real",
            "parameter",
            "Length of cable 1 (suspension point to hook)",
            0.75,
            "m",
            positive=True,
            variability="tunable",
        ),
        Var(
            "L2",
            "Real",
            "parameter",
            "Length of cable 2 (hook to platform centre of mass)",
            0.75,
            "m",
            positive=True,
            variability="tunable",
        ),
        Var(
            "L3",
            "Real",
            "parameter",
            "Length of cable 3 (platform centre of mass to load)",
            0.75,
            "m",
            positive=True,
            variability="tunable",
        ),
        Var(
            "m_cable1", "Real", "parameter", "Mass of cable 1 (uniform rod)", 0.15, "kg", min=0.0, variability="tunable"
        ),
        Var(
            "m_cable2", "Real", "parameter", "Mass of cable 2 (uniform rod)", 0.32, "kg", min=0.0, variability="tunable"
        ),
        Var(
            "m_cable3", "Real", "parameter", "Mass of cable 3 (uniform rod)", 0.1, "kg", min=0.0, variability="tunable"
        ),
        Var(
            "m_hook",
            "Real",
            "parameter",
            "Point mass of the crane hook at joint 2",
            0.0,
            "kg",
            min=0.0,
            variability="tunable",
        ),
        Var(
            "m_platform", "Real", "parameter", "Mass of the platform", 4.06, "kg", positive=True, variability="tunable"
        ),
        Var(
            "I_platform",
            "Real",
            "parameter",
            "Principal inertia of the platform in its axes",
            (0.0646, 0.0646, 0.0682),
            "kg.m2",
            size=3,
            positive=True,
            variability="tunable",
        ),
        Var(
            "m_load",
            "Real",
            "parameter",
            "Mass of the slung load (point mass)",
            1.4,
            "kg",
            positive=True,
            variability="tunable",
        ),
        Var("g", "Real", "parameter", "Gravitational acceleration", 9.81, "m/s2", positive=True),
        Var(
            "d_joint",
            "Real",
            "parameter",
            "Viscous damping of each joint",
            0.0,
            "N.m.s/rad",
            size=N_Q,
            min=0.0,
            variability="tunable",
        ),
        Var("q_start", "Real", "parameter", "Initial joint angles", _Q_START, "rad", size=N_Q),
        Var("qd_start", "Real", "parameter", "Initial joint rates", _Q_START, "rad/s", size=N_Q),
        Var("n_substeps", "Integer", "parameter", "RK4 substeps per communication step", 1, min=1, max=100000),
        Var(
            "suspension_input",
            "Integer",
            "parameter",
            "How the suspension point's motion comes in: 0 = acceleration a_suspension (held over a step); "
            "1 = velocity v_suspension: over a step [t, t+h] the acceleration (v_suspension - v_s(t))/h, "
            "so that the suspension point's velocity v_s reaches v_suspension at t+h (first order in h)",
            0,
            min=0,
            max=1,
        ),
        # inputs
        Var("F_x", "Real", "input", "Platform thrust force along body x", 0.0, "N"),
        Var("F_y", "Real", "input", "Platform thrust force along body y", 0.0, "N"),
        Var("tau_z", "Real", "input", "Platform torque about body z", 0.0, "N.m"),
        Var("F_wind_platform", "Real", "input", "External force on the platform, world axes", 0.0, "N", size=3),
        Var("F_wind_load", "Real", "input", "External force on the load, world axes", 0.0, "N", size=3),
        Var(
            "a_suspension",
            "Real",
            "input",
            "Acceleration of the suspension point, world axes (used when suspension_input = 0)",
            0.0,
            "m/s2",
            size=3,
        ),
        Var(
            "v_suspension",
            "Real",
            "input",
            "Velocity of the suspension point, world axes (used when suspension_input = 1; its value at "
            "initialization is the start velocity)",
            0.0,
            "m/s",
            size=3,
        ),
        # outputs
        Var("q", "Real", "output", "Joint angles", unit="rad", size=N_Q),
        Var("qd", "Real", "output", "Joint rates", unit="rad/s", size=N_Q),
        Var(
            "p_platform",
            "Real",
            "output",
            "Platform position relative to the suspension point, world axes",
            unit="m",
            size=3,
        ),
        Var(
            "euler_platform",
            "Real",
            "output",
            "Platform roll, pitch, yaw (R2 = Rz(yaw) Ry(pitch) Rx(roll))",
            unit="rad",
            size=3,
        ),
        Var(
            "v_platform_body",
            "Real",
            "output",
            "Platform velocity relative to the suspension point, platform axes",
            unit="m/s",
            size=3,
        ),
        Var(
            "imu_load_acc",
            "Real",
            "output",
            "Load IMU specific force (acceleration minus gravity), load axes",
            unit="m/s2",
            size=3,
        ),
        Var("imu_load_gyro", "Real", "output", "Load IMU angular rate, load axes", unit="rad/s", size=3),
        Var("E_total", "Real", "output", "Total mechanical energy (suspension-point frame)", unit="J"),
        Var(
            "F_suspension",
            "Real",
            "output",
            "Force the cable exerts on the suspension point (on the crane), world axes: Newton-Euler of the "
            "whole hanging system at the end of the step; (0, 0, -m_total g) at rest",
            unit="N",
            size=3,
        ),
    ),
    internals=(
        Internal("x", size=14, description="integration state [q, qd]"),
        Internal("qdd", size=N_Q, description="joint accelerations at the end of the last step"),
        Internal("pvec", size=12, description="generated model parameter vector"),
        Internal(
            "terms",
            size=126,
            description=("factored M, its reciprocal diagonal, h, J, Jp, Jl at the state of the last step's end"),
        ),
        Internal("terms_key", size=29, description="the x, pvec and g_eff the terms are of"),
        Internal("terms_valid", ctype="int", description="1 when terms holds a factored M"),
        Internal(
            "a_s",
            size=3,
            description="suspension-point acceleration of the last step (derived when suspension_input = 1)",
        ),
        Internal(
            "v_s", size=3, description="suspension-point velocity at the end of the last step (suspension_input = 1)"
        ),
    ),
    # the suspension point as a power port (OSP-IS): the crane's side takes F_suspension, gives v_suspension
    osp=(OspGroup("suspension", effort="F_suspension", flow="v_suspension"),),
)

#: The physical parameters' start values (the paper's Section V.A), by FMU parameter name; the
#: twin's :class:`~fmus.plant.twin.PlantParams` and the estimator's nominal model take theirs here.
PARAMETER_DEFAULTS = {
    v.name: v.start
    for v in CONTRACT.variables
    if getattr(v, "causality", None) == "parameter"
    and v.name not in ("q_start", "qd_start", "n_substeps", "suspension_input")
}
