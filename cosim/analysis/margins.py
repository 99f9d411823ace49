"""Stability margins of the loop broken at the wrench: loop-at-a-time, SISO and MIMO disk margins.

Conventions (negative feedback): ``L = -K P`` at the plant input (:func:`~cosim.analysis.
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
    """``logspace(-3, 4, n)`` plus the imaginary parts of the poles of ``sys`` (and +-0.1 %)."""
    w = np.logspace(-3, 4, n)
    if sys is not None:
        im = np.abs(np.linalg.eigvals(np.asarray(sys.A))).astype(float) if sys.nstates else []
        extra = [x * f for x in im if 1e-3 < x < 1e4 for f in (0.999, 1.0, 1.001)]
        w = np.unique(np.concatenate([w, extra]))
    return w


def _with_delay(L, delay: float):
    import control

    if delay <= 0:
        return L
    num, den = control.pade(delay, 3)
    d = control.ss(control.tf(num, den))
    n = L.ninputs
    blocks = control.append(*([d] * n)) if n > 1 else d
    blocks = control.ss(blocks.A, blocks.B, blocks.C, blocks.D, inputs=list(L.input_labels),
                        outputs=[f"{u}_delayed" for u in L.input_labels], name="zoh_delay")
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
    gms, pms, _, wpcs, wgcs, _ = control.stability_margins(L, returnall=True)
    axis = _axis_poles(L)
    keep = [i for i, wp in enumerate(np.atleast_1d(wpcs))
            if wp > 1e-6 and not np.any(np.abs(axis - wp) <= 1e-6 * max(1.0, wp))]
    gms = np.atleast_1d(gms)[keep]
    wpcs = np.atleast_1d(wpcs)[keep]
    up = [(g, wp) for g, wp in zip(gms, wpcs) if g > 1]
    lo = [(g, wp) for g, wp in zip(gms, wpcs) if g < 1]
    gm_up = min(up) if up else (float("inf"), None)
    gm_lo = max(lo) if lo else (0.0, None)
    pms, wgcs = np.atleast_1d(pms), np.atleast_1d(wgcs)
    if pms.size:
        k = int(np.argmin(np.abs(pms)))
        pm, wgc = float(pms[k]), float(wgcs[k])
    else:
        pm, wgc = float("inf"), None
    H = np.asarray(control.frequency_response(L, w).complex).reshape(-1)
    dist = np.abs(1.0 + H)
    k = int(np.argmin(dist))
    dm, dgm, dpm = control.disk_margins(L, w)

    def db(g):
        return None if g in (0.0, float("inf")) else float(20 * np.log10(g))

    return {
        "gm_upper": float(gm_up[0]), "gm_upper_dB": db(gm_up[0]), "w_gm_upper_rad_s": gm_up[1],
        "gm_lower": float(gm_lo[0]), "gm_lower_dB": db(gm_lo[0]), "w_gm_lower_rad_s": gm_lo[1],
        "pm_deg": pm, "w_crossover_rad_s": wgc,
        "delay_margin_s": float(np.deg2rad(pm) / wgc) if wgc and np.isfinite(pm) else None,
        "Ms": float(1.0 / dist[k]), "w_Ms_rad_s": float(w[k]),
        "disk_margin": float(dm), "disk_gm_dB": float(dgm), "disk_pm_deg": float(dpm),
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


def loop_margins(plant, controller, *, omega=None, delay: float = 0.0,
                 tau_motor: float = 0.0) -> dict:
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
    out["mimo"] = mimo_margins(loop_transfer(plant, controller, tau_motor=tau_motor), omega,
                               delay=delay)
    return out
