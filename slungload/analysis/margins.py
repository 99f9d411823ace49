"""Stability margins of the loop broken at the wrench: loop-at-a-time, SISO and MIMO disk margins.

Conventions (negative feedback): ``L = -K P`` at the plant input (:func:`~slungload.analysis.
closed_loop.loop_transfer`), input sensitivity ``S = (I + L)^-1``.  The open-loop plant has
undamped poles on the imaginary axis (the swings) and the yaw's double integrator, where
``|L| = inf``; a phase crossover there (or at ``omega -> 0``) is not a gain margin and is
dropped.  The loop is conditionally stable, so the gain margin has two sides: ``gm_lower`` (the
largest gain *reduction* factor below 1 that destabilizes; 0 when none) and ``gm_upper`` (the
smallest increase; ``inf`` when none).  ``Ms = max |S|`` (SISO) and ``max sigma_max(S)`` (MIMO)
come from the frequency grid, which is dense (``logspace(-3, 4, 4000)`` by default) and includes
the open-loop resonances.  Disk margins are python-control's ``disk_margins`` (balanced, skew 0;
the MIMO one needs ``slycot``).  A zero-order hold of step ``T`` costs about the delay ``T/2``:
``delay`` inserts it as a 3rd-order Pade approximation in every channel.
"""

from __future__ import annotations

import numpy as np

from .closed_loop import loop_transfer
from .names import WRENCH

__all__ = ["default_omega", "siso_margins", "mimo_margins", "loop_margins"]


def default_omega(sys=None, n: int = 4000) -> np.ndarray:
    """``logspace(-3, 4, n)`` plus points 0.1 % either side of each pole's modulus (never on an
    imaginary-axis pole itself)."""
    w = np.logspace(-3, 4, n)
    if sys is not None:
        im = np.abs(np.linalg.eigvals(np.asarray(sys.A))).astype(float) if sys.nstates else []
        extra = [x * f for x in im if 1e-3 < x < 1e4 for f in (0.999, 1.001)]
        w = np.unique(np.concatenate([w, extra]))
        axis = _axis_poles(sys)
        w = w[[not np.any(np.abs(axis - x) <= 1e-9 * max(1.0, x)) for x in w]]
    return w


def _evaluator(L):
    """``H(omega)`` of a SISO state-space loop, by a linear solve (no polynomials)."""
    A, B = np.asarray(L.A, dtype=float), np.asarray(L.B, dtype=float).reshape(-1)
    C, D = np.asarray(L.C, dtype=float).reshape(-1), float(np.asarray(L.D).reshape(-1)[0])
    eye = np.eye(A.shape[0])

    def H(w):
        if A.shape[0] == 0:
            return complex(D)
        return complex(C @ np.linalg.solve(1j * w * eye - A, B) + D)

    return H


def _crossings(f, w, vals, blocked):
    """Roots of the real function ``f`` between grid points where ``vals`` changes sign, except
    across ``blocked`` frequencies (poles on the axis), refined by Brent's method."""
    from scipy.optimize import brentq

    out = []
    for a, b, fa, fb in zip(w[:-1], w[1:], vals[:-1], vals[1:]):
        if fa == 0.0:
            out.append(float(a))
        elif fa * fb < 0 and not np.any((blocked > a) & (blocked < b)):
            out.append(float(brentq(f, a, b, xtol=1e-12 * b, rtol=1e-13)))
    return out


def _with_delay(L, delay: float):
    import control

    if delay <= 0:
        return L
    num, den = control.pade(delay, 3)
    d = control.ss(control.tf(num, den))
    n = L.ninputs
    blocks = control.append(*([d] * n)) if n > 1 else d
    blocks = control.ss(
        blocks.A,
        blocks.B,
        blocks.C,
        blocks.D,
        inputs=list(L.input_labels),
        outputs=[f"{u}_delayed" for u in L.input_labels],
        name="zoh_delay",
    )
    return control.series(blocks, L)


def _axis_poles(L, tol: float = 1e-6) -> np.ndarray:
    p = np.linalg.eigvals(np.asarray(L.A)) if L.nstates else np.zeros(0)
    return np.abs(p[np.abs(p.real) <= tol * max(1.0, np.abs(p).max(initial=0.0))].imag)


def siso_margins(L, omega=None, *, delay: float = 0.0) -> dict:
    """Gain (both sides), phase, delay and disk margins and ``Ms`` of a SISO loop ``L``.

    Examples
    --------
    >>> import control
    >>> m = siso_margins(control.ss(control.tf([4.0], [1.0, 2.0, 0.0])))
    >>> round(m["pm_deg"], 2), m["gm_upper"], round(m["Ms"], 3)
    (51.83, inf, 1.468)
    """
    import control

    L = _with_delay(L, delay)
    w = default_omega(L) if omega is None else np.asarray(omega, dtype=float)
    axis = _axis_poles(L)
    H = _evaluator(L)
    Hw = np.array([H(x) for x in w])
    gm_up, gm_lo = (float("inf"), None), (0.0, None)
    for wp in _crossings(lambda x: H(x).imag, w, Hw.imag, axis):
        h = H(wp)
        if h.real >= 0 or wp <= 1e-6:
            continue
        k = -1.0 / h.real  # the gain factor that puts L(j wp) on -1
        if k > 1 and k < gm_up[0]:
            gm_up = (k, wp)
        elif k < 1 and k > gm_lo[0]:
            gm_lo = (k, wp)
    pm, wgc = float("inf"), None
    for wc in _crossings(lambda x: abs(H(x)) - 1.0, w, np.abs(Hw) - 1.0, axis):
        phase = float(np.degrees(np.angle(H(wc))))  # (-180, 180]
        margin = phase + 180.0 if phase <= 0 else phase - 180.0
        if abs(margin) < abs(pm):
            pm, wgc = margin, wc
    dist = np.abs(1.0 + Hw)
    k = int(np.argmin(dist))
    dm, dgm, dpm = control.disk_margins(L, w)

    def db(g):
        return None if g in (0.0, float("inf")) else float(20 * np.log10(g))

    return {
        "gm_upper": float(gm_up[0]),
        "gm_upper_dB": db(gm_up[0]),
        "w_gm_upper_rad_s": gm_up[1],
        "gm_lower": float(gm_lo[0]),
        "gm_lower_dB": db(gm_lo[0]),
        "w_gm_lower_rad_s": gm_lo[1],
        "pm_deg": pm,
        "w_crossover_rad_s": wgc,
        "delay_margin_s": float(np.deg2rad(pm) / wgc) if wgc and np.isfinite(pm) else None,
        "Ms": float(1.0 / dist[k]),
        "w_Ms_rad_s": float(w[k]),
        "disk_margin": float(dm),
        "disk_gm_dB": float(dgm),
        "disk_pm_deg": float(dpm),
    }


def mimo_margins(L, omega=None, *, delay: float = 0.0) -> dict:
    """MIMO disk margins (simultaneous, independent perturbations in every channel; needs
    ``slycot``) and the peak input sensitivity ``max sigma_max((I + L)^-1)``."""
    import control

    L = _with_delay(L, delay)
    w = default_omega(L) if omega is None else np.asarray(omega, dtype=float)
    n = L.ninputs
    H = np.moveaxis(np.asarray(control.frequency_response(L, w).complex).reshape(n, n, -1), -1, 0)
    smin = np.linalg.svd(np.eye(n)[None] + H, compute_uv=False)[:, -1]
    k = int(np.argmin(smin))
    out = {"peak_input_sensitivity": float(1.0 / smin[k]), "w_peak_rad_s": float(w[k])}
    try:
        dm, dgm, dpm = control.disk_margins(L, w)
    except (ImportError, control.ControlMIMONotImplemented) as exc:  # no slycot
        out["disk_margin"] = None
        out["note"] = f"MIMO disk margins need slycot ({type(exc).__name__}: {exc})"
        return out
    out.update({"disk_margin": float(dm), "disk_gm_dB": float(dgm), "disk_pm_deg": float(dpm)})
    return out


def loop_margins(plant, controller, *, omega=None, delay: float = 0.0, tau_motor: float = 0.0) -> dict:
    """Loop-at-a-time margins of every wrench channel (others closed) and the MIMO margins.

    Returns
    -------
    dict
        ``{"channels": {"F_x": siso_margins(...), ...}, "mimo": mimo_margins(...),
        "delay_s": delay}``
    """
    out = {"channels": {}, "delay_s": float(delay), "tau_motor_s": float(tau_motor)}
    for ch in WRENCH:
        L = loop_transfer(plant, controller, ch, tau_motor=tau_motor)
        out["channels"][ch] = siso_margins(L, omega, delay=delay)
    out["mimo"] = mimo_margins(loop_transfer(plant, controller, tau_motor=tau_motor), omega, delay=delay)
    return out
