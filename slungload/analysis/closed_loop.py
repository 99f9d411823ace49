"""Closing the loop on the linear plant: controllers linearized with their integrators, eigenvalues.

A control law of :mod:`controllers` is a function ``u = g(q, qd, z)`` with, when it has integral
action (eq 36), the state ``z = int (q_d,s - q_s) dt`` advanced by ``step``.  It is linearized
through its public interface only:

* ``D = du/dx`` (3x14) by central differences of ``ctrl(t, q, qd)`` (one Richardson step) with
  the integrator at its equilibrium value;
* for a stateful law (``ctrl.stateful``, ``ctrl.integral``, ``ctrl.reference``): the state is
  set by ``reset()`` and one ``step`` of ``dt = 1`` s from ``q_s = q_d,s - z``, which leaves
  ``integral == z`` (checked); ``C = du/dz`` by central differences the same way, and
  ``dz/dt = q_d,s - q_s`` gives ``A = 0``, ``B = [-I, 0]``.

The controller is a ``control.StateSpace`` with inputs ``q[1]..q[7], qd[1]..qd[7]``, outputs
``F_x F_y tau_z`` and states ``z[1]..z[3]``, so :func:`close_loop` connects it to the plant by
signal names (``control.interconnect``).  Between them sits the actuator's linear region: the
realized wrench equals the command while it is attainable (identity), or, with a motor lag
``tau_motor > 0``, follows it through ``tau_motor du/dt = u_cmd - u`` on each channel (the
least-norm thrusts are linear in the command, and the wrench of the lagged thrusts is ``A F``).
The controller runs in zero-order hold in the co-simulation; :func:`dominant` can map the loop
sampled at the controller step back to the s-plane to show how little that changes, and
:func:`rest_loop` gives the sampled loop's ``|z|`` and a scan of the gain on the wrench (the
numbers the study report quotes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .equilibrium import set_integral
from .names import N_Q, STATE_NAMES, WRENCH

__all__ = [
    "Z_NAMES",
    "linearize_controller",
    "set_integral",
    "close_loop",
    "dominant",
    "Dominant",
    "loop_transfer",
    "closed_loop_eigenvalues",
    "RestLoop",
    "rest_loop",
]

#: States of a controller's slow integral action (eq 36).
Z_NAMES = ("z[1]", "z[2]", "z[3]")
_S = slice(0, 3)


def _richardson(f, x0, h):
    """Jacobian of ``f`` at ``x0``: central differences, one Richardson step."""
    x0 = np.asarray(x0, dtype=float)
    cols = []
    for j in range(x0.size):

        def d(e, j=j):
            a = x0.copy()
            b = x0.copy()
            a[j] += e
            b[j] -= e
            return (f(a) - f(b)) / (2 * e)

        cols.append((4 * d(h / 2) - d(h)) / 3)
    return np.column_stack(cols)


def linearize_controller(ctrl, q0=None, z0=None, *, t: float = 0.0, h: float = 1e-4, name: str = "controller"):
    """The control law linearized at ``(q0, qd = 0, z0)`` as a named StateSpace.

    Parameters
    ----------
    ctrl : controllers.Controller
    q0 : 7 floats, optional
        Joint angles of the operating point (default 0).
    z0 : 3 floats, optional
        Integrator value there (stateful laws; default 0). The law's state is reset afterwards.
    h : float
        Finite-difference step (rad, rad/s, rad s).

    Examples
    --------
    >>> from controllers import build_controller
    >>> K = linearize_controller(build_controller("sim-fl"))
    >>> K.nstates, K.output_labels
    (0, ['F_x', 'F_y', 'tau_z'])
    """
    import control

    q0 = np.zeros(N_Q) if q0 is None else np.asarray(q0, dtype=float)
    x0 = np.concatenate([q0, np.zeros(N_Q)])
    stateful = bool(getattr(ctrl, "stateful", False))
    z0 = np.zeros(3) if z0 is None else np.asarray(z0, dtype=float)
    if stateful:
        set_integral(ctrl, z0, t)

    def u_of_x(x):
        return np.asarray(ctrl(t, x[:N_Q], x[N_Q:]), dtype=float)

    D = _richardson(u_of_x, x0, h)
    if not stateful:
        return control.ss(
            np.zeros((0, 0)),
            np.zeros((0, 2 * N_Q)),
            np.zeros((3, 0)),
            D,
            inputs=list(STATE_NAMES),
            outputs=list(WRENCH),
            name=name,
        )

    def u_of_z(z):
        set_integral(ctrl, z, t)
        return np.asarray(ctrl(t, q0, np.zeros(N_Q)), dtype=float)

    C = _richardson(u_of_z, z0, h)
    ctrl.reset()
    B = np.zeros((3, 2 * N_Q))
    B[:, _S] = -np.eye(3)
    return control.ss(
        np.zeros((3, 3)), B, C, D, inputs=list(STATE_NAMES), outputs=list(WRENCH), states=list(Z_NAMES), name=name
    )


def _actuator(tau_motor: float, name: str = "actuator"):
    import control

    cmd = [f"{w}_cmd" for w in WRENCH]
    if tau_motor <= 0:
        return control.ss(
            np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((3, 0)), np.eye(3), inputs=cmd, outputs=list(WRENCH), name=name
        )
    a = 1.0 / tau_motor
    return control.ss(
        -a * np.eye(3),
        a * np.eye(3),
        np.eye(3),
        np.zeros((3, 3)),
        inputs=cmd,
        outputs=list(WRENCH),
        states=[f"u[{i}]" for i in (1, 2, 3)],
        name=name,
    )


def _renamed_outputs(sys, mapping: dict, name: str):
    import control

    outs = [mapping.get(o, o) for o in sys.output_labels]
    return control.ss(
        sys.A,
        sys.B,
        sys.C,
        sys.D,
        inputs=list(sys.input_labels),
        outputs=outs,
        states=list(sys.state_labels),
        name=name,
    )


def close_loop(plant, controller, *, tau_motor: float = 0.0, name: str = "closed_loop"):
    """The autonomous closed loop plant + (actuator) + controller, outputs the plant's states.

    The states are the plant's (``plant_q[1]``...), the controller's and the actuator's, each
    prefixed with its system's name.

    Examples
    --------
    >>> from fmus.plant.twin import PlantTwin
    >>> from controllers import build_controller
    >>> from slungload.analysis import exact_linearization
    >>> K = linearize_controller(build_controller("sim-fl"))
    >>> cl = close_loop(exact_linearization(PlantTwin()), K)
    >>> round(float(np.linalg.eigvals(cl.A).real.max()), 4)
    -0.3367
    """
    import control

    systems = [plant, controller]
    if tau_motor > 0:
        systems = [
            plant,
            _renamed_outputs(controller, {w: f"{w}_cmd" for w in WRENCH}, controller.name),
            _actuator(tau_motor),
        ]
    return control.interconnect(
        systems, inplist=[], outlist=list(plant.output_labels), outputs=list(plant.output_labels), name=name
    )


def loop_transfer(plant, controller, channel: str | None = None, *, tau_motor: float = 0.0):
    """The loop broken at the plant's wrench input, negative-feedback convention (``-K P``).

    ``channel=None``: the 3x3 MIMO loop ``L`` (all channels broken), inputs ``F_x F_y tau_z``
    at the plant, outputs the same at the controller.  ``channel="F_y"``: the SISO loop of that
    channel with the other two closed (loop-at-a-time).
    """
    import control

    broken = list(WRENCH) if channel is None else [channel]
    if channel is not None and channel not in WRENCH:
        raise ValueError(f"channel must be one of {WRENCH}, got {channel!r}")
    ren = {w: f"{w}_ctrl" for w in broken}
    ctrl = controller
    systems = [plant]
    if tau_motor > 0:
        ctrl = _renamed_outputs(controller, {w: f"{w}_cmd" for w in WRENCH}, controller.name)
        act = _actuator(tau_motor)
        systems.append(_renamed_outputs(act, ren, act.name))
    else:
        ctrl = _renamed_outputs(controller, ren, controller.name)
    systems.append(ctrl)
    KP = control.interconnect(systems, inplist=broken, outlist=[ren[w] for w in broken], name=f"L_{channel or 'mimo'}")
    return control.ss(
        KP.A,
        KP.B,
        -KP.C,
        -KP.D,
        inputs=broken,
        outputs=[f"{w}_ctrl" for w in broken],
        states=list(KP.state_labels),
        name=KP.name,
    )


@dataclass(frozen=True)
class Dominant:
    """The least-damped closed-loop mode.

    Attributes
    ----------
    eigenvalue : complex
        With ``Im >= 0``; ``sigma = Re``.
    multiplicity : int
        Eigenvalues within 1e-6 relative (the x/y pair of the symmetric plant counts 2).
    zeta, omega_n, omega_d : float
    settling_1pct_s, settling_2pct_s : float
        ``ln(100) / |sigma|`` and ``ln(50) / |sigma|`` (``inf`` when not stable).
    """

    eigenvalue: complex
    multiplicity: int
    zeta: float
    omega_n: float
    omega_d: float
    settling_1pct_s: float
    settling_2pct_s: float

    @property
    def sigma(self) -> float:
        return float(self.eigenvalue.real)

    def as_dict(self) -> dict:
        return {
            "re": self.sigma,
            "im": float(self.eigenvalue.imag),
            "multiplicity": self.multiplicity,
            "zeta": self.zeta,
            "omega_n_rad_s": self.omega_n,
            "omega_d_rad_s": self.omega_d,
            "decay_rate_1_s": -self.sigma,
            "settling_time_1pct_s": self.settling_1pct_s,
            "settling_time_2pct_s": self.settling_2pct_s,
        }


def closed_loop_eigenvalues(sys_or_A) -> np.ndarray:
    """Eigenvalues sorted by real part, largest (least stable) first."""
    A = np.asarray(getattr(sys_or_A, "A", sys_or_A), dtype=float)
    lam = np.linalg.eigvals(A)
    return lam[np.lexsort((-np.abs(lam.imag), -lam.real))]


def dominant(sys_or_A, *, sample_time: float | None = None) -> Dominant:
    """The dominant (largest real part) closed-loop eigenvalue and what it predicts.

    With ``sample_time``, the loop is first discretized with a zero-order hold at that step
    (``expm``) and its eigenvalues mapped back by ``log(z) / T``.
    """
    A = np.asarray(getattr(sys_or_A, "A", sys_or_A), dtype=float)
    if sample_time:
        from scipy.linalg import expm

        lam = np.log(np.linalg.eigvals(expm(A * sample_time)).astype(complex)) / sample_time
    else:
        lam = np.linalg.eigvals(A)
    top = lam[np.argmax(lam.real)]
    top = complex(top.real, abs(top.imag))
    mult = int(np.sum(np.abs(lam - top) <= 1e-6 * max(1.0, abs(top))))
    wn = abs(top)
    s = -top.real
    zeta = s / wn if wn > 0 else 1.0
    ts1 = np.log(100.0) / s if s > 0 else float("inf")
    ts2 = np.log(50.0) / s if s > 0 else float("inf")
    return Dominant(top, mult, float(zeta), float(wn), float(abs(top.imag)), float(ts1), float(ts2))


@dataclass(frozen=True)
class RestLoop:
    """The closed loop at rest: continuous eigenvalues, sampled ones, and the gain scan.

    The states are the plant's ``[q, qd]`` and, for a law with integral action, its integrators
    ``z`` (so a law with eq 36 is analysed with them, not as its proportional part alone).
    """

    eig: np.ndarray  # continuous closed loop (14, or 17 with the integrators)
    eig_sampled: np.ndarray  # z of the loop sampled at the controller step (plant in ZOH)
    dt: float
    scan: tuple  # ((k, max Re of the loop with the wrench scaled by k), ...)

    @property
    def max_real(self) -> float:
        """Largest real part of the continuous closed loop (1/s)."""
        return float(self.eig.real.max())

    @property
    def frequency(self) -> float:
        """|Im| of the continuous eigenvalue with the largest real part (rad/s)."""
        return float(abs(self.eig[np.argmax(self.eig.real)].imag))

    @property
    def fastest(self) -> float:
        """Largest |s| of the continuous closed loop (rad/s)."""
        return float(np.abs(self.eig).max())

    @property
    def max_z(self) -> float:
        """Largest |z| of the sampled loop (above 1: unstable at this controller rate)."""
        return float(np.abs(self.eig_sampled).max())

    @property
    def min_stable_gain(self) -> float | None:
        """Smallest scanned factor on the wrench down to which the loop stays stable (None: not at 1)."""
        best = None
        for k, re in self.scan:
            if re >= 0:
                break
            best = k
        return best


def rest_loop(plant_params, ctrl, dt: float, gains=(1.0, 0.5, 0.2, 0.1, 0.05)) -> RestLoop:
    """Law ``ctrl`` on the plant (``plant_params``: FMU parameter names) linearized at rest.

    The plant is linearized exactly (:func:`~slungload.analysis.exact.exact_linearization`), the
    law through its interface (:func:`linearize_controller`, integrators included). The sampled
    loop is what the co-simulation runs: the plant's exact zero-order-hold discretization over
    the controller step ``dt``, the law's integrators advanced by forward Euler as the law steps
    them. ``gains`` are the factors on the whole wrench scanned for
    :attr:`RestLoop.min_stable_gain` (descending): a saturating actuator acts on the loop as a
    reduced gain.

    Examples
    --------
    >>> from controllers import build_controller
    >>> loop = rest_loop({}, build_controller("sim-fl"), 1e-3)
    >>> round(loop.max_real, 4), loop.max_z < 1, loop.min_stable_gain
    (-0.3367, True, 0.1)
    """
    from scipy.linalg import expm

    from fmus.plant.twin import PlantTwin

    from .exact import exact_linearization

    plant = exact_linearization(PlantTwin(plant_params))
    law = linearize_controller(ctrl)
    A, B = np.asarray(plant.A, dtype=float), np.asarray(plant.B, dtype=float)
    Ac, Bc, Cc, Dc = (np.asarray(m, dtype=float) for m in (law.A, law.B, law.C, law.D))
    n, m = A.shape[0], Ac.shape[0]

    def continuous(k: float) -> np.ndarray:
        if not m:
            return A + k * B @ Dc
        return np.block([[A + k * B @ Dc, k * B @ Cc], [Bc, Ac]])

    big = np.zeros((n + B.shape[1], n + B.shape[1]))
    big[:n, :n], big[:n, n:] = A, B
    E = expm(big * dt)
    Ad, Bd = E[:n, :n], E[:n, n:]
    if m:
        sampled = np.block([[Ad + Bd @ Dc, Bd @ Cc], [dt * Bc, np.eye(m) + dt * Ac]])
    else:
        sampled = Ad + Bd @ Dc
    scan = tuple((float(k), float(np.linalg.eigvals(continuous(k)).real.max())) for k in gains)
    return RestLoop(np.linalg.eigvals(continuous(1.0)), np.linalg.eigvals(sampled), float(dt), scan)
