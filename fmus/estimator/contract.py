"""The estimator FMU's public contract: sensor inputs, estimates out, every tuning knob a parameter.

State orders (also the order of ``Q_diag``, ``P0_diag`` and of the local ``P``):

* ``load_estimator = 0`` (the paper's eqs 26-33): EKF state ``[q1..q5, qd1..qd5, L1]``
  (n = 11), process noise ``Q_platform``; ``P0_diag`` is read at those states' entries of the
  full order below.  The load's ``q6, q7`` and rates come from the complementary filter
  (eq 33).
* ``load_estimator = 1`` (the paper's future work): EKF state ``[q1..q7, qd1..qd7, L1]``
  (n = 15), process noise ``Q_full``, with the load IMU as a measurement.

The two EKFs have their own process noise because the platform-only one must absorb the
swinging load's unmodelled forces in its rates (paper, Section IV): with the full EKF's small
``Q`` on ``qd`` it attributes them to ``L1`` instead (about +3 cm of bias in scenario 2).  The
load hangs at the platform's centre of mass, so the yaw rate ``qd3`` is barely disturbed and
keeps a small ``Q``.

Measurement vector order (``V_diag``, ``z_held``): ``[v_x, v_y, v_z, roll, pitch, yaw,
acc_x, acc_y, acc_z, gyro_x, gyro_y, gyro_z]``.
"""

from __future__ import annotations

from fmus.contract import Contract, Internal, Var
from fmus.plant.contract import PARAMETER_DEFAULTS as _PLANT

__all__ = ["CONTRACT", "N_X_MAX", "N_Z"]

N_X_MAX = 15
N_Z = 12

_SIGMA = {"v": 0.02, "att": 0.005, "yaw": 0.02, "acc": 0.05, "gyro": 0.005}
_V_DIAG = (
    (_SIGMA["v"] ** 2,) * 3
    + (_SIGMA["att"] ** 2,) * 2
    + (_SIGMA["yaw"] ** 2,)
    + (_SIGMA["acc"] ** 2,) * 3
    + (_SIGMA["gyro"] ** 2,) * 3
)
# Process noise spectral densities [q (rad^2/s), qd (rad^2/s^3), L1 (m^2/s)].
_Q_PLATFORM = (1e-8,) * 5 + (1e-2, 1e-2, 1e-4, 1e-2, 1e-2) + (1e-6,)
_Q_FULL = (1e-8,) * 7 + (1e-4,) * 7 + (1e-6,)
# Initial covariance [q (rad^2), qd (rad^2/s^2), L1 (m^2)]. The fast subsystem's angles q4, q5
# (cable 2 relative to cable 1) get (0.02 rad)^2: with the light hook, cable 2 hangs in line
# with cable 1 unless a force kinks them, and every initial state of the paper has q4 = q5 = 0.
# A 0.2 rad prior there lets the first attitude samples split the platform's tilt evenly
# between cable 1 and the stiff fast mode, whose oscillation then leaves the EKF inconsistent
# (errors of 10 sigma and more) for seconds.
_P0_DIAG = (0.04,) * 3 + (4e-4,) * 2 + (0.04,) * 2 + (0.04,) * 7 + (0.01,)


def _p(name, desc, start, unit=None, **kw):
    return Var(name, "Real", "parameter", desc, start, unit, **kw)


CONTRACT = Contract(
    model_identifier="estimator",
    model_name="slungload.estimator",
    description=(
        "State estimator of the suspended platform and its load (Das et al., T-ASE "
        "2025, Section IV): continuous-discrete EKF with the cable length L1 as a "
        "state, the load's complementary filter (eq 33), sensor noise and "
        "sample-and-hold per stream"
    ),
    variables=(
        # ---------------------------------------------------------------- structure
        Var(
            "load_estimator",
            "Integer",
            "parameter",
            "0: platform EKF (eqs 26-31) + complementary filter for the load (eq 33); "
            "1: EKF whose state includes the load (q6, q7, rates), with the load IMU",
            0,
            min=0,
            max=1,
        ),
        # ---------------------------------------------------------------- model (nominal)
        _p("L1_guess", "Initial estimate of the cable-1 length (the EKF's L1 state)", _PLANT["L1"], "m", positive=True),
        _p("L2", "Length of cable 2 (hook to platform centre of mass)", _PLANT["L2"], "m", positive=True),
        _p("L3", "Length of cable 3 (platform centre of mass to load)", _PLANT["L3"], "m", positive=True),
        _p("m_cable1", "Mass of cable 1 (uniform rod)", _PLANT["m_cable1"], "kg", min=0.0),
        _p("m_cable2", "Mass of cable 2 (uniform rod)", _PLANT["m_cable2"], "kg", min=0.0),
        _p("m_cable3", "Mass of cable 3 (uniform rod)", _PLANT["m_cable3"], "kg", min=0.0),
        _p("m_hook", "Point mass of the crane hook at joint 2", _PLANT["m_hook"], "kg", min=0.0),
        _p("m_platform", "Mass of the platform", _PLANT["m_platform"], "kg", positive=True),
        _p(
            "I_platform",
            "Principal inertia of the platform in its axes",
            _PLANT["I_platform"],
            "kg.m2",
            size=3,
            positive=True,
        ),
        _p("m_load", "Mass of the slung load (point mass)", _PLANT["m_load"], "kg", positive=True),
        _p("g", "Gravitational acceleration", _PLANT["g"], "m/s2", positive=True),
        Var(
            "lump_load",
            "Boolean",
            "parameter",
            "Platform EKF only: add m_load + m_cable3 to the platform mass (a point mass at "
            "the platform centre of mass, where cable 3 hangs); false drops the load",
            True,
        ),
        # ---------------------------------------------------------------- EKF tuning
        _p("q_hat_start", "Initial estimate of the joint angles", (0.0,) * 7, "rad", size=7),
        _p("qd_hat_start", "Initial estimate of the joint rates", (0.0,) * 7, "rad/s", size=7),
        _p(
            "P0_diag",
            "Initial covariance diagonal, order [q1..q7, qd1..qd7, L1] (SI units squared)",
            _P0_DIAG,
            size=N_X_MAX,
            positive=True,
        ),
        _p(
            "Q_platform",
            "Platform-only EKF: process noise spectral density diagonal, order "
            "[q1..q5, qd1..qd5, L1] (SI units squared per second)",
            _Q_PLATFORM,
            size=11,
            min=0.0,
        ),
        _p(
            "Q_full",
            "Full EKF: process noise spectral density diagonal, order [q1..q7, "
            "qd1..qd7, L1] (SI units squared per second)",
            _Q_FULL,
            size=N_X_MAX,
            min=0.0,
        ),
        _p(
            "V_diag",
            "Measurement noise variance diagonal, order [v_x v_y v_z roll pitch yaw "
            "acc_x acc_y acc_z gyro_x gyro_y gyro_z] (SI units squared); the full EKF adds the "
            "process noise's accelerations to the acc block",
            _V_DIAG,
            size=N_Z,
            positive=True,
        ),
        _p(
            "L1_hold",
            "Time after the start during which L1 is a Schmidt consider state: its "
            "uncertainty enters the gains of the other states, but it is not corrected",
            0.5,
            "s",
            min=0.0,
        ),
        Var(
            "n_substeps",
            "Integer",
            "parameter",
            "RK4 substeps per communication step for the propagation of x and P (eq 28)",
            1,
            min=1,
            max=1000,
        ),
        Var(
            "P_propagation",
            "Integer",
            "parameter",
            "Covariance propagation (eq 28): 0 = the Riccati equation by RK4 with F at every "
            "stage; 1 = discrete, Phi = expm(F h) and Van Loan's Qd to third order from one F "
            "per step; 2 = as 1 with F, Phi and Qd computed at the steps with an EKF correction "
            "and held over the steps between (the correction interval); 3 = P propagated at each "
            "correction over the interval since the previous one in one transition, F the "
            "trapezoid of F(x, u_mean) at the interval's ends, u_mean the wrench's time "
            "average, an interval closed after at most 10 steps and 10 ms (P between is that of the last "
            "interval's end); the full EKF, corrected by "
            "its IMU at every step at the default rates, propagates as 1 under 3",
            3,
            min=0,
            max=3,
        ),
        # ---------------------------------------------------------------- load filter
        _p("alpha_cf", "Complementary filter weight of the accelerometer tilt (eq 33)", 0.4, min=0.0, max=1.0),
        _p("f_lpf", "Cut-off of the load IMU's 2nd-order Butterworth low-pass", 50.0, "1/s", positive=True),
        # ---------------------------------------------------------------- sensors
        _p("rate_fc", "Sample rate of the flight controller's velocity and roll/pitch", 100.0, "1/s", positive=True),
        _p("rate_mag", "Sample rate of the magnetometer yaw", 10.0, "1/s", positive=True),
        _p("rate_imu", "Sample rate of the load IMU", 1000.0, "1/s", positive=True),
        Var("noise_on", "Boolean", "parameter", "Add Gaussian noise to every sample", True),
        Var(
            "seed", "Integer", "parameter", "Seed of the sensor noise (one stream per sensor)", 1, min=0, max=2147483647
        ),
        _p("sigma_v", "Noise standard deviation of the platform velocity", _SIGMA["v"], "m/s", min=0.0),
        _p("sigma_att", "Noise standard deviation of roll and pitch", _SIGMA["att"], "rad", min=0.0),
        _p("sigma_yaw", "Noise standard deviation of the magnetometer yaw", _SIGMA["yaw"], "rad", min=0.0),
        _p("sigma_acc", "Noise standard deviation of the load accelerometer", _SIGMA["acc"], "m/s2", min=0.0),
        _p("sigma_gyro", "Noise standard deviation of the load gyro", _SIGMA["gyro"], "rad/s", min=0.0),
        # ---------------------------------------------------------------- inputs
        Var("v_platform_body", "Real", "input", "Platform velocity, platform axes (plant)", 0.0, "m/s", size=3),
        Var(
            "euler_platform",
            "Real",
            "input",
            "Platform roll, pitch, yaw (R2 = Rz(yaw) Ry(pitch) Rx(roll)) (plant)",
            0.0,
            "rad",
            size=3,
        ),
        Var(
            "imu_load_acc",
            "Real",
            "input",
            "Load IMU specific force, load axes (plant)",
            (0.0, 0.0, 9.81),
            "m/s2",
            size=3,
        ),
        Var("imu_load_gyro", "Real", "input", "Load IMU angular rate, load axes (plant)", 0.0, "rad/s", size=3),
        Var("F_x", "Real", "input", "Commanded platform force along body x", 0.0, "N"),
        Var("F_y", "Real", "input", "Commanded platform force along body y", 0.0, "N"),
        Var("tau_z", "Real", "input", "Commanded platform torque about body z", 0.0, "N.m"),
        # ---------------------------------------------------------------- outputs
        Var("q_hat", "Real", "output", "Estimated joint angles", unit="rad", size=7),
        Var("qd_hat", "Real", "output", "Estimated joint rates", unit="rad/s", size=7),
        Var("L1_hat", "Real", "output", "Estimated length of cable 1", unit="m"),
        # ---------------------------------------------------------------- diagnostics
        Var("n_x", "Integer", "local", "Dimension of the EKF state (11 or 15)"),
        Var(
            "P",
            "Real",
            "local",
            "EKF covariance, row-major n_x x n_x in the first n_x^2 elements (state order of load_estimator)",
            size=N_X_MAX * N_X_MAX,
        ),
        Var("z_held", "Real", "local", "Sensor samples as held (noise included), measurement order", size=N_Z),
        Var(
            "q_load_cf",
            "Real",
            "local",
            "Complementary filter's q6, q7 (relative to the platform; computed in both modes)",
            unit="rad",
            size=2,
        ),
        Var("qd_load_cf", "Real", "local", "Complementary filter's q6, q7 rates", unit="rad/s", size=2),
    ),
    internals=(
        Internal("x", size=N_X_MAX, description="EKF state (order of load_estimator)"),
        Internal("rng", "unsigned long long", 12, "xoshiro256** states of the fc, mag and imu noise streams"),
        Internal("next_sample", size=3, description="index of each stream's next sample"),
        Internal("started", "int", description="the sample schedule is anchored"),
        Internal("t_start", description="time of the first step (start of the L1 hold)"),
        Internal("warned", "int", 3, "undersampling warning issued per stream"),
        Internal("lpf_coef", size=5, description="IMU low-pass b0 b1 b2 a1 a2"),
        Internal("lpf_state", size=12, description="IMU low-pass states, 2 per channel"),
        Internal("imu_filtered", size=6, description="low-passed load acc and gyro"),
        Internal("cf_tilt", size=2, description="load roll and pitch (world), eq 33"),
        Internal("imu_seen", "int", description="an IMU sample has arrived"),
        Internal("held", "int", description="P_propagation 2: a transition is held"),
        Internal("h_held", description="the step size of the held transition"),
        Internal("Phi_held", size=N_X_MAX * N_X_MAX, description="P_propagation 2: the held Phi (row-major n_x x n_x)"),
        Internal("Qa_held", size=N_X_MAX * N_X_MAX, description="the held (A Q + Q A^T) h/2, upper triangle (ekf.h)"),
        Internal(
            "Qb_held", size=N_X_MAX * N_X_MAX, description="the held (A^2 Q + 2 A Q A^T + Q A^2T) h/6, upper triangle"
        ),
        Internal("iv_open", "int", description="P_propagation 3: an interval is open"),
        Internal("iv_x0", size=N_X_MAX, description="P_propagation 3: x at the interval's start"),
        Internal("iv_u", size=3, description="P_propagation 3: integral of the wrench over the interval"),
        Internal("iv_time", description="P_propagation 3: the interval's length so far"),
        Internal("iv_steps", "int", description="P_propagation 3: the interval's steps so far"),
        Internal(
            "u_last",
            size=3,
            description="wrench [F_x, F_y, tau_z] held over the step that ended at the "
            "current time (the plant's IMU output at t reflects it)",
        ),
    ),
)
