"""Plant FMU -> estimator FMU at a fixed communication step, for the estimator's tests and figures.

No orchestrator: the plant's sensor outputs at ``t`` are the estimator's inputs over
``[t, t + h]``; the wrench input is zero (an uncontrolled swing).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tests.fmus.plant.fmu_driver import Slave

__all__ = ["SCENARIO2", "SENSOR_NAMES", "Run", "run", "time_to_converge"]

#: Scenario 2 of the paper: initial joint angles, rad.
SCENARIO2 = (0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15)

#: The plant outputs the estimator reads, by the same names on both sides.
SENSOR_NAMES = tuple(f"{base}[{i + 1}]" for base in
                     ("v_platform_body", "euler_platform", "imu_load_acc", "imu_load_gyro")
                     for i in range(3))


@dataclass
class Run:
    """Samples of one run, every ``every`` steps (row k at time ``t[k]``)."""

    t: np.ndarray
    q: np.ndarray          # plant truth, (n, 7)
    qd: np.ndarray
    q_hat: np.ndarray      # estimator, (n, 7)
    qd_hat: np.ndarray
    L1_hat: np.ndarray     # (n,)
    P: list                # covariance matrices when requested, else []
    us_per_step: float     # wall time of the estimator's doStep through fmpy, microseconds

    def rms(self, t_from: float = 0.0):
        """RMS errors (q, qd) over samples with t >= t_from."""
        sel = self.t >= t_from
        eq = self.q_hat[sel] - self.q[sel]
        eqd = self.qd_hat[sel] - self.qd[sel]
        return np.sqrt(np.mean(eq**2, axis=0)), np.sqrt(np.mean(eqd**2, axis=0))


def run(fmus, stop_time, estimator=None, plant=None, q0=SCENARIO2, h=1e-3, every=10,
        with_P=False) -> Run:
    """Step the plant and the estimator together from ``q0`` for ``stop_time`` seconds."""
    pl = Slave(fmus["plant"], {**{f"q_start[{i + 1}]": v for i, v in enumerate(q0)},
                               "n_substeps": 2, **(plant or {})}, instance="plant")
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
    steps = int(round(stop_time / h))
    t, tr, ee, Ps = [], [], [], []
    busy = 0.0
    for k in range(steps):
        es.fmu.setReal(dst, pl.fmu.getReal(src))
        tic = time.perf_counter()
        es.fmu.doStep(k * h, h)
        busy += time.perf_counter() - tic
        pl.fmu.doStep(k * h, h)
        if (k + 1) % every == 0:
            t.append((k + 1) * h)
            tr.append(pl.fmu.getReal(truth))
            ee.append(es.fmu.getReal(est))
            if with_P:
                Ps.append(np.reshape(es.fmu.getReal(vr_P), (n_x, n_x)))
    pl.close()
    es.close()
    tr, ee = np.array(tr), np.array(ee)
    return Run(np.array(t), tr[:, :7], tr[:, 7:], ee[:, :7], ee[:, 7:14], ee[:, 14], Ps,
               busy / steps * 1e6)


def time_to_converge(t, values, target, tol) -> float:
    """First time after which ``|values - target| < tol`` holds to the end (inf if never)."""
    bad = np.nonzero(np.abs(np.asarray(values) - target) >= tol)[0]
    if len(bad) == 0:
        return 0.0
    if bad[-1] == len(values) - 1:
        return float("inf")
    return float(t[bad[-1] + 1])
