"""Linearization of any Co-Simulation plant FMU by finite differences of its communication step.

A Co-Simulation FMU only offers the map ``Phi(x0, u, h)``: the state its outputs report after one
``doStep`` of length ``h`` from the state ``x0`` with inputs ``u`` held.  The state is reached
through start values (``q_start[i]`` for output ``q[i]``; a vendor names them in ``start_names``)
and, after initialization, is saved with ``fmi2GetFMUstate`` so the input perturbations restore
the base state instead of re-initializing.  Two ways to turn ``Phi`` into ``(A, B)``:

``"logm"`` (default; at an equilibrium)
    Around an equilibrium the variational flow is linear and time invariant, so
    ``[[Phi_x, Phi_u], [0, I]] = expm([[A, B], [0, 0]] h)`` and one matrix logarithm divided by
    ``h`` gives ``A`` and ``B`` together.  The only errors are the FMU's integration error
    (RK4: ``(h_sub |lambda|)^4 / 120`` relative) and the finite differences.
``"richardson"`` (any state)
    ``D(h) = [Phi_x - I, Phi_u] / h = [A, B] + O(h)`` is extrapolated to ``h -> 0`` from
    ``h, h/2, h/4, h/8`` (Richardson, eliminating ``h, h^2, h^3``).

The derivatives ``Phi_x``, ``Phi_u`` are central differences with one Richardson step in the
perturbation (``(4 D(d/2) - D(d)) / 3``, error ``O(d^4)``).  An FMU that cannot save its state
(``canGetAndSetFMUstate="false"``, as some vendors' plants) is re-initialized for every
perturbation instead, with a :class:`FmuStateWarning` saying so; an FMU without start values for
its states cannot be linearized this way and :class:`~cosim.errors.FmuError` says which are
missing.
"""

from __future__ import annotations

import shutil
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim import errors

from .equilibrium import OperatingPoint
from .names import STATE_NAMES, WRENCH, named_ss

__all__ = ["FmuStateWarning", "FmuLinearization", "fmu_linearization", "start_name"]


class FmuStateWarning(UserWarning):
    """The FMU cannot save and restore its state: every perturbation re-initializes it."""


def start_name(state: str) -> str:
    """Our convention for the start value of a state output: ``q[3]`` -> ``q_start[3]``."""
    base, br, idx = state.partition("[")
    return f"{base}_start{br}{idx}"


@dataclass(frozen=True)
class FmuLinearization:
    """What :func:`fmu_linearization` measured.

    Attributes
    ----------
    sys : control.StateSpace
        The linear model, named like the FMU's variables.
    A, B : numpy arrays
        Its matrices (``B`` over ``inputs``).
    method : str
        ``"logm"`` or ``"richardson"``.
    state_io : str
        ``"get/set FMU state"`` or ``"re-initialization"`` (the fallback).
    f0 : numpy array
        ``(Phi(x0, u0, h) - x0) / h``: how far the base point is from an equilibrium.
    n_steps : int
        ``doStep`` calls used.
    """

    sys: object
    A: np.ndarray
    B: np.ndarray
    method: str
    state_io: str
    f0: np.ndarray
    n_steps: int


class _Runner:
    """One FMI 2.0 Co-Simulation instance driven for ``Phi(x0, u, h)``."""

    def __init__(
        self,
        path: Path,
        parameters: Mapping[str, float],
        states: Sequence[str],
        starts: Sequence[str],
        inputs: Sequence[str],
    ):
        from fmpy.fmi2 import FMU2Slave

        from cosim.fmi.file import extract_fmu, inspect_fmu

        info = inspect_fmu(path)
        md = info.description
        if md.fmiVersion != "2.0" or md.coSimulation is None:
            raise errors.FmuError(
                f"{path}: linearization needs an FMI 2.0 Co-Simulation FMU "
                f"(this one is FMI {md.fmiVersion}"
                f"{'' if md.coSimulation else ', without Co-Simulation'})"
            )
        vars_ = {v.name: v for v in md.modelVariables}
        problems = [f"no output '{s}' (a state to linearize)" for s in states if s not in vars_]
        problems += [
            f"no start value '{s}' for the state '{x}' (re-initializing to a perturbed "
            f"state needs one; pass start_names)"
            for x, s in zip(states, starts)
            if s not in vars_
        ]
        problems += [f"no input '{u}'" for u in inputs if u not in vars_]
        problems += [f"no parameter '{p}'" for p in parameters if p not in vars_]
        if problems:
            raise errors.FmuError(f"{path}: cannot linearize: " + "; ".join(problems), problems)
        self.path = path
        self.can_state = bool(md.coSimulation.canGetAndSetFMUstate)
        self.vr_x = [vars_[s].valueReference for s in states]
        self.vr_start = [vars_[s].valueReference for s in starts]
        self.vr_u = [vars_[u].valueReference for u in inputs]
        self.par = [(vars_[k].valueReference, vars_[k].type, v) for k, v in parameters.items()]
        self.tmp = tempfile.mkdtemp(prefix="slungload-linearize-")
        extract_fmu(info, self.tmp)
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self.tmp,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="linearize",
        )
        self.fmu.instantiate()
        self.fresh = True
        self.n_steps = 0

    def init(self, x0, u) -> None:
        f = self.fmu
        if not self.fresh:
            f.reset()
        self.fresh = False
        f.setupExperiment(startTime=0.0)
        for vr, typ, v in self.par:
            if typ == "Integer":
                f.setInteger([vr], [int(v)])
            elif typ == "Boolean":
                f.setBoolean([vr], [bool(v)])
            else:
                f.setReal([vr], [float(v)])
        f.setReal(self.vr_start, [float(v) for v in x0])
        f.setReal(self.vr_u, [float(v) for v in u])
        f.enterInitializationMode()
        f.exitInitializationMode()

    def step(self, u, h: float) -> np.ndarray:
        self.fmu.setReal(self.vr_u, [float(v) for v in u])
        self.fmu.doStep(0.0, h)
        self.n_steps += 1
        return np.array(self.fmu.getReal(self.vr_x))

    def close(self) -> None:
        try:
            self.fmu.terminate()
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.tmp, ignore_errors=True)


def _phi_jacobians(run: _Runner, x0, u0, h, dx, du, use_state: bool):
    """(Phi_x, Phi_u, Phi(x0, u0)) by central differences with one Richardson step.

    ``Phi_u`` has one column per entry of ``du`` (the first inputs of ``u0``; the rest are held).
    """
    n, m = len(x0), len(du)
    run.init(x0, u0)
    base = run.fmu.getFMUstate() if use_state else None
    phi0 = run.step(u0, h)

    def phi(x, u):
        if use_state and x is x0:
            run.fmu.setFMUstate(base)
        else:
            run.init(x, u)
        return run.step(u, h)

    def column(x_of, u_of, d):
        def diff(e):
            return (phi(x_of(e), u_of(e)) - phi(x_of(-e), u_of(-e))) / (2 * e)

        return (4 * diff(d / 2) - diff(d)) / 3

    def bump(v0, j):
        def v(e):
            out = np.array(v0, dtype=float)
            out[j] += e
            return out

        return v

    Px = np.zeros((n, n))
    for j in range(n):
        Px[:, j] = column(bump(x0, j), lambda e: u0, dx[j])
    Pu = np.zeros((n, m))
    for j in range(m):
        Pu[:, j] = column(lambda e: x0, bump(u0, j), du[j])
    if base is not None:
        run.fmu.freeFMUstate(base)
    return Px, Pu, phi0


def fmu_linearization(
    path,
    op: OperatingPoint | None = None,
    *,
    inputs=WRENCH,
    parameters: Mapping[str, float] | None = None,
    states: Sequence[str] = STATE_NAMES,
    start_names: Sequence[str] | None = None,
    method: str = "logm",
    h: float | None = None,
    dx: float | Sequence[float] = 1e-3,
    du: float | Sequence[float] = 1e-2,
    name: str = "plant",
) -> FmuLinearization:
    """Linearize the Co-Simulation FMU at ``path`` around ``op`` by finite differences.

    Parameters
    ----------
    path : str or Path
        FMI 2.0 Co-Simulation FMU.
    op : OperatingPoint, optional
        Base state (``q``; rates zero) and constant inputs; default the zero equilibrium.
    inputs : names
        FMU inputs to differentiate (default the wrench); the other inputs of ``op`` that the
        FMU has are held at their values.
    parameters : mapping, optional
        Parameter values set before initialization (e.g. ``{"n_substeps": 10}``).
    states, start_names
        The outputs that are the state, and the start values that set them (default
        :func:`start_name` of each).
    method : {"logm", "richardson"}
        See the module docstring; ``"logm"`` is exact only at an equilibrium.
    h : float, optional
        Communication step (default 0.01 for ``logm``, 1e-3 for the largest Richardson step).
    dx, du : float or sequence
        Perturbations of the states and inputs.

    Returns
    -------
    FmuLinearization

    Warns
    -----
    FmuStateWarning
        The FMU cannot get and set its state (the fallback re-initializes every time).

    Examples
    --------
    >>> from slungload.defaults import project_fmu
    >>> lin = fmu_linearization(project_fmu("plant"), parameters={"n_substeps": 10})
    >>> lin.sys.state_labels[:2], lin.state_io
    (['q[1]', 'q[2]'], 'get/set FMU state')
    """
    from scipy.linalg import logm

    if method not in ("logm", "richardson"):
        raise ValueError(f"method must be 'logm' or 'richardson', got {method!r}")
    op = OperatingPoint.rest() if op is None else op
    path = Path(path)
    starts = list(start_names) if start_names is not None else [start_name(s) for s in states]
    all_in = op.inputs()
    x0 = np.concatenate([op.q, np.zeros(len(states) - len(op.q))])
    n, m = len(states), len(inputs)
    dxs = np.broadcast_to(np.asarray(dx, dtype=float), (n,))
    dus = np.broadcast_to(np.asarray(du, dtype=float), (m,))
    from cosim.fmi.file import inspect_fmu

    names = {v.name for v in inspect_fmu(path).description.modelVariables}
    held = [k for k in all_in if k in names and k not in inputs]
    problems = [
        f"op sets {k} = {v:g} but the FMU has no such input" for k, v in all_in.items() if v != 0.0 and k not in names
    ]
    if problems:
        raise errors.FmuError(f"{path}: " + "; ".join(problems), problems)
    order = list(inputs) + held
    u0 = np.array([all_in.get(k, 0.0) for k in order])
    run = _Runner(path, dict(parameters or {}), list(states), starts, order)
    use_state = run.can_state
    if not use_state:
        warnings.warn(
            FmuStateWarning(
                f"{path}: canGetAndSetFMUstate is false, so the base state cannot be saved and "
                "restored: every perturbation re-initializes the FMU (fmi2Reset, start values, "
                "initialization); slower, and the base point must be reachable through start values"
            ),
            stacklevel=2,
        )
    try:
        if method == "logm":
            h = 0.01 if h is None else float(h)
            Px, Pu, phi0 = _phi_jacobians(run, x0, u0, h, dxs, dus, use_state)
            Z = np.zeros((n + m, n + m))
            Z[:n, :n], Z[:n, n:], Z[n:, n:] = Px, Pu, np.eye(m)
            L = logm(Z) / h
            if np.iscomplexobj(L):
                L = L.real
            A, B = L[:n, :n], L[:n, n:]
        else:
            h = 1e-3 if h is None else float(h)
            levels = []
            for k in range(4):
                hk = h / 2**k
                Px, Pu, p0 = _phi_jacobians(run, x0, u0, hk, dxs, dus, use_state)
                levels.append(np.hstack([Px - np.eye(n), Pu]) / hk)
                if k == 0:
                    phi0 = p0
            for j in range(1, 4):  # Richardson table in h: eliminate h, h^2, h^3
                levels = [(2**j * levels[i + 1] - levels[i]) / (2**j - 1) for i in range(len(levels) - 1)]
            A, B = levels[0][:, :n], levels[0][:, n:]
    finally:
        run.close()
    f0 = (phi0 - x0) / h
    sys = named_ss(A, B, states=states, inputs=list(inputs), name=name)
    return FmuLinearization(
        sys, A, B, method, "get/set FMU state" if use_state else "re-initialization", f0, run.n_steps
    )
