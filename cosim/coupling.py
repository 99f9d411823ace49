"""Coupling schemes of the master: what a block's coupled inputs are over a macro step (extrapolated, iterated).

The master's default, ``gauss_seidel``, holds each input at its value at the start of the step
(zero-order hold): first order in the communication step. The schemes here run in a loop of their
own (:func:`run_coupled`, called by :class:`~cosim.master.Master`; Python calls per block, not the
compiled runs of :mod:`cosim.fmi.group`), and change only what a block is given for the step:

- ``extrapolate`` (``order`` 1 or 2): each connected input, over the step ``[t, t + H]`` of its
  block, is the mean over the step of the polynomial through its values at the block's last 2
  (order 1) or 3 (order 2) communication points; a Co-Simulation FMU holds an input constant over
  a step, so that mean is the one constant that carries the polynomial's integral. Second order in
  the step whichever ``order`` (the held constant leaves the input's slope out: the local error is
  O(H^3)); order 2 only changes the constant. The first steps use what history there is.
- ``iterate``: every block is stepped from its state at ``t`` (saved by
  :meth:`~cosim.blocks.Block.save_state`, for an FMU ``fmi2GetFMUstate`` / ``fmi3GetFMUState``),
  the outputs at ``t + h`` are computed in signal-flow order, and the step is rolled back and
  repeated with the new end values of the inputs until they change by at most ``tolerance``
  (relative to ``max(1, |u|)``) between two iterations. Over the step an input is the mean of
  its values at the start and at the end (``inputs: trapezoid``, second order) or its value at the
  end (``inputs: end``, first order, implicit-Euler-like). The first guess of the end values is
  the linear extrapolation of the last two. Every block that is not an observer must be able to
  save its state, and all must have the base step; observers step once per macro step.

``connections`` says which connected inputs a scheme applies to: ``all`` (the default, so a
scenario that names a scheme keeps what it had), ``bonds`` (the inputs that carry a declared power
bond's effort or flow, :mod:`cosim.observe.bonds`: the physical ports), or a list of ``block.port``
inputs (a whole array port for its elements). Every other input is held at its value at the start
of the step, as ``gauss_seidel`` holds it: a sampled controller's command stays a sampled command.
Under ``iterate`` every block is still rolled back and stepped again, but only the chosen inputs
are iterated and checked against the tolerance.

Events apply at the first communication point at or after their time, as in the default scheme;
ordering and algebraic-loop checks are the system's (:meth:`~cosim.system.System.order`).
"""

from __future__ import annotations

import functools
import math
import time as _time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim import errors
from cosim.blocks import parse_port_ref
from cosim.system import resolve_ports

if TYPE_CHECKING:
    from cosim.blocks import Block

# the master (cosim.master.Master), its record and timing are typed Any here: the master imports this module
Master = Any

__all__ = [
    "Coupling",
    "SCHEMES",
    "CONNECTIONS",
    "coupling_options",
    "check_coupling",
    "coupled_inputs",
    "hold_rule",
    "run_coupled",
    "extrapolation_weights",
]

#: The coupling schemes, the default first.
SCHEMES = ("gauss_seidel", "extrapolate", "iterate")
#: The named sets of connections a scheme may apply to (or a list of ``block.port`` inputs), the default first.
CONNECTIONS = ("all", "bonds")
_KEYS = {
    "gauss_seidel": ("scheme",),
    "extrapolate": ("scheme", "order", "connections"),
    "iterate": ("scheme", "tolerance", "max_iterations", "inputs", "connections"),
}
_INPUTS = ("trapezoid", "end")


@dataclass(frozen=True)
class Coupling:
    """A coupling scheme and its settings (see the module docstring).

    Attributes
    ----------
    scheme : str
        ``gauss_seidel`` (the default: zero-order hold), ``extrapolate`` or ``iterate``.
    order : int
        ``extrapolate``: 1 (linear) or 2 (quadratic).
    tolerance : float
        ``iterate``: largest change of an input between two iterations, relative to ``max(1, |u|)``.
    max_iterations : int
        ``iterate``: iterations of a step before it fails.
    inputs : str
        ``iterate``: ``trapezoid`` (the mean of the start and end values) or ``end``.
    connections : str or tuple of str
        ``extrapolate``, ``iterate``: the connected inputs the scheme applies to, ``all``,
        ``bonds`` or ``block.port`` references (the others are held, as ``gauss_seidel`` does).
    """

    scheme: str = "gauss_seidel"
    order: int = 1
    tolerance: float = 1e-10
    max_iterations: int = 20
    inputs: str = "trapezoid"
    connections: str | tuple[str, ...] = "all"


def coupling_options(raw: Mapping[str, Any] | str | None, where: str = "simulation.coupling") -> Coupling:
    """The scheme of a scenario's ``simulation.coupling`` (a name, or a mapping with ``scheme``);
    all problems are listed at once.

    Examples
    --------
    >>> coupling_options({"scheme": "extrapolate", "order": 2})
    Coupling(scheme='extrapolate', order=2, tolerance=1e-10, max_iterations=20, inputs='trapezoid', connections='all')
    >>> coupling_options({"scheme": "extrapolate", "connections": ["plant.v_suspension"]}).connections
    ('plant.v_suspension',)
    >>> coupling_options("iterate").scheme
    'iterate'
    >>> coupling_options({"scheme": "extrapolate", "order": 3})
    Traceback (most recent call last):
    ...
    cosim.errors.ScenarioError: invalid coupling options
      - simulation.coupling.order: expected 1 or 2, got 3
    """
    if raw is None:
        return Coupling()
    data = {"scheme": raw} if isinstance(raw, str) else dict(raw)
    scheme = data.get("scheme", "gauss_seidel")
    if scheme not in SCHEMES:
        raise errors.ScenarioError(
            "invalid coupling options", [f"{where}.scheme: {scheme!r} is not one of {', '.join(SCHEMES)}"]
        )
    problems = [
        f"{where}: '{k}' does not apply to the scheme {scheme} (it takes: {', '.join(_KEYS[scheme])})"
        for k in data
        if k not in _KEYS[scheme]
    ]
    order = data.get("order", 1)
    if order not in (1, 2) or isinstance(order, bool):
        problems.append(f"{where}.order: expected 1 or 2, got {order!r}")
    tol = data.get("tolerance", 1e-10)
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0:
        problems.append(f"{where}.tolerance: expected a number > 0, got {tol!r}")
    n = data.get("max_iterations", 20)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        problems.append(f"{where}.max_iterations: expected an integer >= 1, got {n!r}")
    inputs = data.get("inputs", "trapezoid")
    if inputs not in _INPUTS:
        problems.append(f"{where}.inputs: {inputs!r} is not one of {', '.join(_INPUTS)}")
    conns = data.get("connections", "all")
    if isinstance(conns, str):
        if conns not in CONNECTIONS:
            problems.append(
                f"{where}.connections: {conns!r} is not one of {', '.join(CONNECTIONS)} "
                "(or a list of 'block.port' inputs)"
            )
    elif isinstance(conns, (list, tuple)) and all(isinstance(c, str) for c in conns):
        conns = tuple(conns)
    else:
        problems.append(f"{where}.connections: expected all, bonds or a list of 'block.port' inputs, got {conns!r}")
    if problems:
        raise errors.ScenarioError("invalid coupling options", problems)
    return Coupling(scheme, int(order), float(tol), int(n), str(inputs), conns)


def extrapolation_weights(n_points: int) -> np.ndarray:
    """Weights of the values at ``t, t - H, t - 2H`` (the first ``n_points``) whose sum is the
    mean over ``[t, t + H]`` of the polynomial through them.

    Examples
    --------
    >>> extrapolation_weights(2).tolist()
    [1.5, -0.5]
    >>> (extrapolation_weights(3) * 12).round(12).tolist()
    [23.0, -16.0, 5.0]
    """
    return {1: np.array([1.0]), 2: np.array([1.5, -0.5]), 3: np.array([23.0, -16.0, 5.0]) / 12.0}[n_points]


def hold_rule(coupling: Coupling) -> str:
    """How a block holds an input the scheme applies to over its step (what the bond meter,
    :mod:`cosim.observe.bonds`, integrates): ``zoh`` (its value at the start), ``extrapolate1``,
    ``extrapolate2`` (the mean of the polynomial through its last 2 or 3 values), ``trapezoid``
    (the mean of its start and end values) or ``end``.

    Examples
    --------
    >>> hold_rule(Coupling()), hold_rule(Coupling("extrapolate", 2)), hold_rule(Coupling("iterate"))
    ('zoh', 'extrapolate2', 'trapezoid')
    """
    if coupling.scheme == "extrapolate":
        return f"extrapolate{coupling.order}"
    if coupling.scheme == "iterate":
        return coupling.inputs
    return "zoh"


def coupled_inputs(master: Master, bonds: Any = None) -> tuple[set[str], list[str]]:
    """The connected inputs (scalar ``block.port`` names) the master's scheme applies to
    (``simulation.coupling.connections``; none under ``gauss_seidel``), and the problems of the
    selection. ``bonds`` (default: the master's, :func:`cosim.observe.bonds.attach_bonds`) are
    what ``bonds`` selects: the inputs among their efforts and flows.

    Examples
    --------
    >>> from cosim.blocks import FunctionBlock
    >>> from cosim.master import Master
    >>> from cosim.system import System
    >>> a = FunctionBlock("a", 0.1, {"x": 2}, {"y": 1}, lambda t, u: {"y": 0.0}, direct_feedthrough=False)
    >>> b = FunctionBlock("b", 0.1, {"y": 1}, {"x": 2}, lambda t, u: {"x": [0.0, 0.0]})
    >>> m = Master(System([a, b], [("a.y", "b.y"), ("b.x", "a.x")]), 0.1, coupling=Coupling("extrapolate"))
    >>> sorted(coupled_inputs(m)[0])
    ['a.x[1]', 'a.x[2]', 'b.y']
    >>> m.coupling = Coupling("extrapolate", connections=("a.x", "b.z"))
    >>> chosen, problems = coupled_inputs(m)
    >>> sorted(chosen), problems
    (['a.x[1]', 'a.x[2]'], ["simulation.coupling.connections: block 'b' has no input 'z'"])
    """
    c = master.coupling
    where = "simulation.coupling.connections"
    connected = {
        f"{name}.{port}"
        for name, b in master.system.blocks.items()
        for port in b.inputs
        if f"{name}.{port}" not in master.const_slot
    }
    if c.scheme == "gauss_seidel":
        return set(), []
    if c.connections == "all":
        return connected, []
    problems: list[str] = []
    chosen: set[str] = set()
    if c.connections == "bonds":
        found = list(master.bonds if bonds is None else bonds)
        if not found:
            return chosen, [f"{where}: 'bonds', but no power bond is declared (bonds:, cosim.observe.bonds)"]
        for bond in found:
            for side in (bond.a, bond.b):
                for held, ports in ((side.effort_held, side.effort), (side.flow_held, side.flow)):
                    if held:
                        chosen.update(f"{side.block}.{p}" for p in ports if f"{side.block}.{p}" in connected)
        return chosen, problems
    for ref in c.connections:
        try:
            bname, port = parse_port_ref(ref)
        except errors.WiringError as exc:
            problems.append(f"{where}: {exc}")
            continue
        block = master.system.blocks.get(bname)
        if block is None:
            problems.append(f"{where}: no block '{bname}' (blocks: {', '.join(sorted(master.system.blocks))})")
            continue
        ins = resolve_ports(list(block.inputs), port)
        if ins is None:
            problems.append(f"{where}: block '{bname}' has no input '{port}'")
            continue
        loose = [p for p in ins if f"{bname}.{p}" not in connected]
        if loose:
            problems.append(
                f"{where}: '{ref}' is not driven by a connection ({', '.join(loose)}): "
                "a scheme applies to connected inputs"
            )
        chosen.update(f"{bname}.{p}" for p in ins if f"{bname}.{p}" in connected)
    return chosen, problems


def check_coupling(master: Master) -> list[str]:
    """The problems of the master's scheme with its system, found at set-up: the inputs named in
    ``connections`` that are not connected inputs, and for ``iterate``, the blocks that cannot
    save their state and those not at the base step."""
    c = master.coupling
    problems: list[str] = []
    if isinstance(c.connections, tuple):
        problems.extend(coupled_inputs(master)[1])
    if c.scheme != "iterate":
        return problems
    for name, b in master.system.blocks.items():
        if name in master.observers:
            continue
        if not b.can_save_state():
            what = (
                "its FMU does not declare canGetAndSetFMUstate"
                if b.is_fmu
                else "it declares no state_attributes and does not override save_state and restore_state "
                "(cosim.blocks.Block)"
            )
            problems.append(
                f"block '{name}': the coupling scheme iterate rolls every step back, but {what}; "
                "use the scheme extrapolate, or make the block an observer"
            )
        if master.ratio.get(name, 1) != 1:
            problems.append(
                f"block '{name}': the coupling scheme iterate needs every block at the base step "
                f"{master.h!r} s; it has {b.step_size!r} s"
            )
    return problems


class _Loop:
    """One run of a coupling scheme over the master's blocks, buffers and events."""

    def __init__(self, master: Master, blocks: list[Block], coupled: set[str]) -> None:
        self.m = master
        self.blocks = blocks
        self.sig = master.signals
        self.ratios = [master.ratio[b.name] for b in blocks]
        self.gathers = [master._gather[b.name] for b in blocks]
        calls = [b.step_calls() for b in blocks]
        self.reads = [c[0] for c in calls]
        self.exchanges = [c[1] for c in calls]
        self.early = [b.reads_inputs_early() for b in blocks]
        self.observer = [b.name in master.observers for b in blocks]
        self.alive = list(range(len(blocks)))
        self.outs = [self.sig[master.out_range[b.name][0] : master.out_range[b.name][1]] for b in blocks]
        # per block: positions in u of the connected inputs the scheme applies to and the signal slots that drive them
        self.conn: list[np.ndarray] = []
        self.conn_slots: list[np.ndarray] = []
        for b in blocks:
            slots = master.in_slots[b.name]
            pos = [p for p, port in enumerate(b.inputs) if f"{b.name}.{port}" in coupled]
            self.conn.append(np.asarray(pos, dtype=np.intp))
            self.conn_slots.append(slots[pos] if pos else np.zeros(0, dtype=np.intp))
        self.plan = master._event_plan
        self.ip = 0
        self.iterations = 0
        self.most_iterations = 0

    # -- the phases -----------------------------------------------------------------------
    def events(self, k: int) -> None:
        plan = self.plan
        while self.ip < len(plan) and plan[self.ip][0] <= k:
            plan[self.ip][1]()
            self.ip += 1

    def gather(self, i: int) -> None:
        for g, args in self.gathers[i]:
            g(*args)

    def _guard(self, i: int, t: float, fn: Callable[[], None]) -> None:
        """Call ``fn`` for block ``i``; an observer's failure drops it, any other is raised."""
        try:
            fn()
        except errors.TerminationRequested:
            raise
        except Exception as exc:
            if not self.observer[i]:
                raise
            self.alive, _ = self.m._drop(i, self.blocks[i].name, t, exc, self.alive, [], self.outs)

    def _finite(self, i: int, t: float) -> None:
        if self.m.check_finite and not np.all(np.isfinite(self.outs[i])):
            self.m._check_outputs(self.blocks[i].name, t)

    def evaluate(self, t: float, which: list[int]) -> None:
        """The outputs at ``t`` of the blocks ``which``: state outputs, then exchanges in order."""
        for i in which:
            fn = self.reads[i]
            if fn is not None and i in self.alive:

                def read(i: int = i, fn: Callable[[float], None] = fn) -> None:
                    if self.early[i]:
                        self.gather(i)
                    fn(t)
                    self._finite(i, t)

                self._guard(i, t, read)
        for i in which:
            fn = self.exchanges[i]
            if fn is not None and i in self.alive:

                def exchange(i: int = i, fn: Callable[[float], None] = fn) -> None:
                    self.gather(i)
                    fn(t)
                    self._finite(i, t)

                self._guard(i, t, exchange)

    def advance(self, i: int, t: float, u_step: np.ndarray | None) -> None:
        """Step block ``i`` from ``t`` over its step with its connected inputs ``u_step`` (None: as gathered)."""
        b = self.blocks[i]
        if u_step is not None:
            b.u[self.conn[i]] = u_step
        b.advance_all(t, self.ratios[i] * self.m.h)

    def due(self, k: int) -> list[int]:
        return [i for i in self.alive if k % self.ratios[i] == 0]


def run_coupled(
    master: Master,
    blocks: list[Block],
    n_steps: int,
    record: Any,
    timing: Any,
    progress: Callable[[int, int], None] | None,
) -> dict[str, Any]:
    """The master's run loop under a coupling scheme other than ``gauss_seidel``; returns the
    scheme's figures (:attr:`cosim.master.Result.coupling`)."""
    from cosim.observe.taps import feeder

    c = master.coupling
    coupled, problems = coupled_inputs(master)
    if problems:
        raise errors.WiringError("invalid coupling options", problems)
    lp = _Loop(master, blocks, coupled)
    sig, h, t0 = master.signals, master.h, master.t0
    taps = master.taps
    feed = feeder(taps, sig, master._tap_idx, [(tap.buf, tap.t) for tap in taps])
    log_every = master.log_every
    every_progress = max(1, n_steps // 100)
    last = n_steps
    n_block_steps = 0
    history = [np.zeros((3, len(s))) for s in lp.conn_slots]  # newest first
    n_hist = [0] * len(blocks)
    weights = [extrapolation_weights(n) for n in (1, 2, 3)]
    max_points = c.order + 1

    def row(k: int, t: float) -> None:
        if feed is not None:
            feed(t)
        if log_every and (k % log_every == 0 or k == last):
            record.add(t, sig)
            for listener in master.listeners:
                listener(t, sig)

    def terminated(req: errors.TerminationRequested, i: int, k: int) -> int:
        if master._terminated is None:
            master._terminated = req
        lp.exchanges[i] = None  # no input is set any more: only the outputs at the last point are read
        return min(last, k + lp.ratios[i])

    master._wall0 = wall0 = _time.perf_counter()
    master._k_done = 0
    lp.events(0)
    lp.evaluate(t0, lp.due(0))
    row(0, t0)
    k = 0
    while k < last:
        t = t0 + k * h
        due = lp.due(k)
        n_block_steps += len(due)
        if c.scheme == "extrapolate":
            for i in due:
                lp.gather(i)
                hist = history[i]
                hist[1:] = hist[:-1].copy()
                hist[0] = lp.blocks[i].u[lp.conn[i]]
                n_hist[i] = min(n_hist[i] + 1, max_points)
                u_step = weights[n_hist[i] - 1] @ hist[: n_hist[i]]
                try:
                    lp._guard(i, t, functools.partial(lp.advance, i, t, u_step))
                except errors.TerminationRequested as req:
                    last = terminated(req, i, k)
            k += 1
            lp.events(k)
            lp.evaluate(t0 + k * h, lp.due(k))
        else:
            last = _iterate_step(lp, c, k, t, due, history, n_hist, last, terminated)
            k += 1
            lp.evaluate(t0 + k * h, [i for i in lp.due(k) if lp.observer[i]])
        master._k_done = k
        row(k, t0 + k * h)
        if progress is not None and (k - 1) % every_progress == 0:
            progress(k - 1, n_steps)
    timing.wall_s = _time.perf_counter() - wall0
    timing.macro_steps = last
    timing.block_steps = n_block_steps
    timing.fmu_steps = sum(-(-last // r) for b, r in zip(blocks, lp.ratios) if b.is_fmu)
    timing.simulated_s = last * h
    figures: dict[str, Any] = {"scheme": c.scheme, "coupled_inputs": len(coupled)}
    if c.scheme == "extrapolate":
        figures["order"] = c.order
    if c.scheme == "iterate":
        figures.update(
            iterations=lp.iterations,
            mean_iterations=lp.iterations / last if last else math.nan,
            most_iterations=lp.most_iterations,
            inputs=c.inputs,
            tolerance=c.tolerance,
        )
    return figures


def _iterate_step(
    lp: _Loop,
    c: Coupling,
    k: int,
    t: float,
    due: list[int],
    history: list[np.ndarray],
    n_hist: list[int],
    last: int,
    terminated: Callable[[errors.TerminationRequested, int, int], int],
) -> int:
    """Macro step ``k`` of the scheme iterate (every block is due); returns the last point."""
    h = lp.m.h
    t1 = t + h
    work = [i for i in due if not lp.observer[i]]
    for i in due:
        lp.gather(i)
    for i in due:  # observers: once, with their inputs at t
        if lp.observer[i]:
            lp._guard(i, t, functools.partial(lp.advance, i, t, None))
    u0 = {i: lp.blocks[i].u[lp.conn[i]].copy() for i in work}
    u_all = {i: lp.blocks[i].u.copy() for i in work}  # the unconnected inputs too: events at k + 1 change them
    guess = {}
    for i in work:
        hist = history[i]
        hist[1] = hist[0]
        hist[0] = u0[i]
        n_hist[i] = min(n_hist[i] + 1, 2)
        guess[i] = 2.0 * hist[0] - hist[1] if n_hist[i] == 2 else u0[i].copy()
        lp.blocks[i].save_state(t)
    worst: tuple[float, int, int] = (math.inf, -1, -1)
    for it in range(1, c.max_iterations + 1):
        if it > 1:
            for i in work:
                lp.blocks[i].restore_state(t)
                lp.blocks[i].u[:] = u_all[i]
        for i in work:
            u_step = 0.5 * (u0[i] + guess[i]) if c.inputs == "trapezoid" else guess[i]
            try:
                lp.advance(i, t, u_step)
            except errors.TerminationRequested as req:
                last = terminated(req, i, k)
        lp.events(k + 1)  # idempotent: the setters write values, a parameter is set again after a rollback
        lp.evaluate(t1, work)
        worst = (0.0, -1, -1)
        for i in work:
            new = lp.sig[lp.conn_slots[i]]
            if new.size:
                rel = np.abs(new - guess[i]) / np.maximum(1.0, np.abs(new))
                j = int(np.argmax(rel))
                if rel[j] > worst[0]:
                    worst = (float(rel[j]), i, j)
            guess[i] = new.copy()
        lp.iterations += 1
        lp.most_iterations = max(lp.most_iterations, it)
        if worst[0] <= c.tolerance or last <= k + 1 and lp.m._terminated is not None:
            return last
        lp.ip = _rewind(lp, k + 1)
    _, i, j = worst
    b = lp.blocks[i]
    port = b.inputs[int(lp.conn[i][j])]
    raise errors.StepError(
        t,
        b.name,
        f"the coupling scheme iterate did not converge in step {k} (t = {t!r} -> {t1!r}) within "
        f"{c.max_iterations} iterations: input '{b.name}.{port}' (driven by "
        f"'{lp.m.names[int(lp.conn_slots[i][j])]}') still changed by {worst[0]:.3g} "
        f"(relative to max(1, |u|)) in the last one, above the tolerance {c.tolerance:g} "
        "(simulation.coupling: raise max_iterations or tolerance, or shorten the step)",
    )


def _rewind(lp: _Loop, k: int) -> int:
    """The event plan's position before the events due at ``k`` (applied again in the next iteration)."""
    ip = lp.ip
    while ip > 0 and lp.plan[ip - 1][0] >= k:
        ip -= 1
    return ip
