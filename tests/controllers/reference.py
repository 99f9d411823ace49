"""Direct numpy transcriptions of the paper's equations, on the pure-Python twin.

Not a test module.  Independent of the C helper the controllers use: every quantity comes from
``PlantTwin(backend="python")`` (the generated expressions, interpreted), inverses from numpy,
the yaw Jacobian from finite differences of the platform's Euler angles.
"""

from __future__ import annotations

import functools

import numpy as np

from fmus.plant.twin import PlantTwin

S, F, M = slice(0, 3), slice(3, 5), slice(5, 7)


@functools.lru_cache(maxsize=8)
def python_twin(params=None) -> PlantTwin:
    return PlantTwin(params, backend="python")


def eq3(tw, q, qd):
    """gamma = M^-1 C qd, rho = M^-1 g, lam = M^-1 J^T (eq 3), and J."""
    Mq, h, J, _, _ = tw.dynamics_terms(q, qd)
    g = tw.gravity(q)
    Mi = np.linalg.inv(Mq)
    return Mi @ (h - g), Mi @ g, Mi @ J.T, J


def frozen(q, qd, keep):
    """(q, qd) with the joints outside ``keep`` at zero."""
    q, qd = np.array(q, float), np.array(qd, float)
    mask = np.zeros(7, bool)
    mask[keep] = True
    return np.where(mask, q, 0.0), np.where(mask, qd, 0.0)


def timescale_law(tw, q, qd, gains, approach, slow, z=None, transpose=True):
    """Eqs 13-17 (composite) or 18-20 (superposition), q_d = 0, with eq 36 when ``z`` is given."""
    K = {k: np.diag(v) if np.ndim(v) == 1 else np.asarray(v, float) for k, v in gains.items()}
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    if approach == "composite":
        s_state = frozen(q, qd, [0, 1, 2])
        m_state = frozen(q, qd, [0, 1, 2, 5, 6])
    else:
        s_state = m_state = (q, qd)
    gam, rho, lam, J = eq3(tw, *s_state)
    e_s = K["K_ds"] @ -qd[S] + K["K_ps"] @ -q[S]
    if z is not None:
        e_s = e_s + K["K_is"] @ z
    if slow == "fl":
        u_s = np.linalg.inv(lam[S, :]) @ (e_s + gam[S] + rho[S])
    else:
        J_s = J[:, S]
        u_s = (np.linalg.inv(J_s.T) if transpose else np.linalg.inv(J_s)) @ e_s
    gam, rho, lam, J = eq3(tw, *m_state)
    u_m = np.linalg.inv(lam[M, :2]) @ (K["K_dm"] @ -qd[M] + K["K_pm"] @ -q[M] + gam[M] + rho[M])
    gam, rho, lam, J = eq3(tw, q, qd)
    u_f = np.linalg.inv(lam[F, :2]) @ (K["K_df"] @ -qd[F] + K["K_pf"] @ -q[F] + gam[F] + rho[F])
    return u_s + np.r_[u_m, 0.0] + np.r_[u_f, 0.0]


def task(tw, q, eps=1e-6):
    """x_o = [x, y, psi] from the twin's kinematics and J_o by central differences."""

    def x_o(q):
        k = tw.kinematics(q, np.zeros(7))
        return np.array([k["p_platform"][0], k["p_platform"][1], k["euler_platform"][2]])

    J_o = np.zeros((3, 7))
    for i in range(7):
        d = np.zeros(7)
        d[i] = eps
        J_o[:, i] = (x_o(q + d) - x_o(q - d)) / (2 * eps)
    return x_o(q), J_o


def osc_law(tw, q, qd, gains):
    """Eqs 21-25: u_o = Jbar_o^-T (K_do xd~_o + K_po x~_o), u_l = lam_l^-1 (...), sum."""
    K = {k: np.diag(v) for k, v in gains.items()}
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    Mq, _, J, _, _ = tw.dynamics_terms(q, qd)
    x_o, J_o = task(tw, q)
    J_t = np.vstack([J_o, np.eye(7)[5:7]])
    Z = np.linalg.svd(J_t)[2][5:]
    N = np.linalg.solve(Z @ Mq @ Z.T, Z @ Mq)  # eq 22
    T = np.vstack([J_t, N])
    Jbar = J @ np.linalg.inv(T)  # eqs 23-24
    u_o = np.linalg.inv(Jbar[:, :3].T) @ (K["K_do"] @ -(J_o @ qd) + K["K_po"] @ -x_o)
    gam, rho, lam, _ = eq3(tw, q, qd)
    u_l = np.linalg.inv(lam[M, :2]) @ (K["K_dl"] @ -qd[M] + K["K_pl"] @ -q[M] + gam[M] + rho[M])
    return u_o + np.r_[u_l, 0.0]
