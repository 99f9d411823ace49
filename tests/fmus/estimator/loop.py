"""Plant FMU -> estimator FMU at a fixed communication step, for the estimator's tests and figures.

No orchestrator: the plant's sensor outputs at ``t`` are the estimator's inputs over
``[t, t + h]``.  The wrench is zero (an uncontrolled swing) unless a ``wrench`` law is given:
it is evaluated at ``t`` from the plant's outputs and held over ``[t, t + h]``, given to the plant
and to the estimator alike, as the master does with the actuator's realized wrench.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tests.fmus.plant.fmu_driver import Slave

__all__ = [
    "SCENARIO2",
    "SENSOR_NAMES",
    "WRENCH",
    "Run",
    "SaturatedPlatformPD",
    "AlternatingWrench",
    "run",
    "time_to_converge",
]

#: Scenario 2 of the paper: initial joint angles, rad.
SCENARIO2 = (0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15)

#: The plant outputs the estimator reads, by the same names on both sides.
SENSOR_NAMES = tuple(
    f"{base}[{i + 1}]"
    for base in ("v_platform_body", "euler_platform", "imu_load_acc", "imu_load_gyro")
    for i in range(3)
)

#: The wrench inputs, by the same names on the plant and the estimator.
WRENCH = ("F_x", "F_y", "tau_z")


def _rotation(roll, pitch, yaw):
    """R2 = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw))
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


class SaturatedPlatformPD:
    """PD on the true platform position, saturated like the six 20 N motors (per axis).

    ``F = sat(R2^T (-kp [x, y, 0]) - kd v_body)`` on the horizontal position relative to the
    suspension point, ``tau_z = sat(-kp_yaw q3 - kd_yaw qd3)``.  The defaults command about
    250 N at scenario 2's start, so the wrench sits at its limit at first and then changes by
    newtons per millisecond while the load swings: the large, fast inputs of the closed loop.
    """

    names = (
        tuple(f"p_platform[{i}]" for i in (1, 2, 3))
        + tuple(f"v_platform_body[{i}]" for i in (1, 2, 3))
        + tuple(f"euler_platform[{i}]" for i in (1, 2, 3))
        + ("q[3]", "qd[3]")
    )

    def __init__(self, kp=1000.0, kd=100.0, kp_yaw=2.0, kd_yaw=1.0, f_max=40.0, tau_max=2.0):
        self.kp, self.kd, self.kp_yaw, self.kd_yaw = kp, kd, kp_yaw, kd_yaw
        self.f_max, self.tau_max = f_max, tau_max

    def __call__(self, k, y):
        p, v, euler, q3, qd3 = y[0:3], y[3:6], y[6:9], y[9], y[10]
        F = _rotation(*euler).T @ (-self.kp * np.array([p[0], p[1], 0.0])) - self.kd * v
        tau = -self.kp_yaw * q3 - self.kd_yaw * qd3
        return np.r_[np.clip(F[:2], -self.f_max, self.f_max), np.clip(tau, -self.tau_max, self.tau_max)]


class AlternatingWrench:
    """A wrench that jumps by tens of newtons at every step: ``mean + (-1)^k amplitude``."""

    names = ()

    def __init__(self, mean=(5.0, 3.0, 0.0), amplitude=(20.0, -15.0, 0.3)):
        self.mean, self.amplitude = np.asarray(mean, float), np.asarray(amplitude, float)

    def __call__(self, k, y):
        return self.mean + (1.0 if k % 2 else -1.0) * self.amplitude


@dataclass
class Run:
    """Samples of one run, every ``every`` steps (row k at time ``t[k]``)."""

    t: np.ndarray
    q: np.ndarray  # plant truth, (n, 7)
    qd: np.ndarray
    q_hat: np.ndarray  # estimator, (n, 7)
    qd_hat: np.ndarray
    L1_hat: np.ndarray  # (n,)
    P: list  # covariance matrices when requested, else []
    us_per_step: float  # wall time of the estimator's doStep through fmpy, microseconds
    u: np.ndarray  # wrench held over each step, (steps, 3)

    def rms(self, t_from: float = 0.0):
        """RMS errors (q, qd) over samples with t >= t_from."""
        sel = self.t >= t_from
        eq = self.q_hat[sel] - self.q[sel]
        eqd = self.qd_hat[sel] - self.qd[sel]
        return np.sqrt(np.mean(eq**2, axis=0)), np.sqrt(np.mean(eqd**2, axis=0))


def run(
    fmus, stop_time, estimator=None, plant=None, q0=SCENARIO2, h=1e-3, every=10, with_P=False, wrench=None, offset=0
) -> Run:
    """Step the plant and the estimator together from ``q0`` for ``stop_time`` seconds.

    Samples are taken after the steps ``k`` with ``(k + 1 - offset) % every == 0``.

    ``wrench(k, y)`` (optional) returns ``[F_x, F_y, tau_z]`` for step ``k`` from the plant's
    outputs ``y`` named by ``wrench.names``, read at ``t = k h``.
    """
    pl = Slave(
        fmus["plant"],
        {**{f"q_start[{i + 1}]": v for i, v in enumerate(q0)}, "n_substeps": 2, **(plant or {})},
        instance="plant",
    )
    es = Slave(fmus["estimator"], estimator or {}, instance="estimator")
    pl.initialize()
    es.initialize()
    src = [pl.vr[n] for n in SENSOR_NAMES]
    dst = [es.vr[n] for n in SENSOR_NAMES]
    truth = [pl.vr[f"{b}[{i + 1}]"] for b in ("q", "qd") for i in range(7)]
    est = [es.vr[f"{b}[{i + 1}]"] for b in ("q_hat", "qd_hat") for i in range(7)]
    est.append(es.vr["L1_hat"])
    n_x = int(es.fmu.getInteger([es.vr["n_x"]])[0])
    vr_P = [es.vr[f"P[{i + 1}]"] for i in range(n_x * n_x)]
    u_pl = [pl.vr[n] for n in WRENCH]
    u_es = [es.vr[n] for n in WRENCH]
    law_in = [pl.vr[n] for n in wrench.names] if wrench is not None else []
    steps = int(round(stop_time / h))
    t, tr, ee, Ps = [], [], [], []
    us = np.zeros((steps, 3))
    busy = 0.0
    for k in range(steps):
        if wrench is not None:
            us[k] = wrench(k, np.array(pl.fmu.getReal(law_in)))
            pl.fmu.setReal(u_pl, list(us[k]))
            es.fmu.setReal(u_es, list(us[k]))
        es.fmu.setReal(dst, pl.fmu.getReal(src))
        tic = time.perf_counter()
        es.fmu.doStep(k * h, h)
        busy += time.perf_counter() - tic
        pl.fmu.doStep(k * h, h)
        if (k + 1 - offset) % every == 0:
            t.append((k + 1) * h)
            tr.append(pl.fmu.getReal(truth))
            ee.append(es.fmu.getReal(est))
            if with_P:
                Ps.append(np.reshape(es.fmu.getReal(vr_P), (n_x, n_x)))
    pl.close()
    es.close()
    tr, ee = np.array(tr), np.array(ee)
    return Run(np.array(t), tr[:, :7], tr[:, 7:], ee[:, :7], ee[:, 7:14], ee[:, 14], Ps, busy / steps * 1e6, us)


def time_to_converge(t, values, target, tol) -> float:
    """First time after which ``|values - target| < tol`` holds to the end (inf if never)."""
    bad = np.nonzero(np.abs(np.asarray(values) - target) >= tol)[0]
    if len(bad) == 0:
        return 0.0
    if bad[-1] == len(values) - 1:
        return float("inf")
    return float(t[bad[-1] + 1])
