"""Power bonds between blocks: the energy each side of a coupling put in, and what the coupling created.

A bond joins two effort/flow pairs (force/velocity, torque/angular velocity; vectors allowed) of
two blocks. Side ``a`` delivers the power ``P_a = e_a . f_a``, side ``b`` receives ``P_b = e_b .
f_b``. Each side's energy is integrated from the values *that side's block saw* over each of its
steps ``[t_j, t_j + H]`` (``H`` its communication step): an input of the block is held at the
value it stepped with (zero-order hold, the master's), an output of the block is taken linear
between its communication points; the energy of a step is the trapezoid of the power seen,
``H/2 (e(t_j) f(t_j) + e(t_j+H-) f(t_j+H-))`` (exact when one of the pair is held). So
``residual = E_b - E_a`` is the energy the coupling itself created (negative: dissipated), and
``exchanged`` (half the sum of each side's ``int |P| dt``) is the scale it is read against.

Under a coupling scheme that changes what a block is given over its step (:mod:`cosim.coupling`:
``extrapolate``, ``iterate``, on the inputs its ``connections`` choose) the held value of such an
input of an FMU is the one it stepped with (:attr:`BondSide.effort_hold`, ``flow_hold``:
:func:`cosim.coupling.hold_rule`), recomputed from the values at the block's communication points:
the extrapolating polynomial's mean over the step, or the mean of the start and end values
(``iterate``: the end values converged to the scheme's tolerance, so to that tolerance). A
block without :meth:`~cosim.blocks.Block.advance` (a Python block) computes at its
communication points from the values there: held at the start, whatever the scheme.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cosim import errors
from cosim.blocks import Block, parse_port_ref
from cosim.coupling import coupled_inputs, extrapolation_weights, hold_rule
from cosim.system import resolve_ports

__all__ = [
    "Bond",
    "BondSide",
    "BondMeter",
    "plan_bonds",
    "attach_bonds",
    "bonds_of",
    "bond_kpis",
    "BOND_KPIS",
    "PREFIX",
]

#: The keys of each bond's entry in ``kpis.json`` (``bonds: {name: {...}}``).
BOND_KPIS = ("energy_a_J", "energy_b_J", "residual_J", "residual_relative", "exchanged_J", "peak_power_W")
#: Prefix of the bond columns of the KPIs' record and the log's full-rate rows (``bonds.NAME.P_a``).
PREFIX = "bonds."
#: Columns per bond: the power of each side at each macro step (``e . f`` of the values there),
#: each side's energy so far, and the energy exchanged so far.
_COLUMNS = ("P_a", "P_b", "E_a", "E_b", "exchanged")


@dataclass(frozen=True)
class BondSide:
    """One side of a bond: a block's effort and flow ports (scalar names, equal in number), their
    slots in the master's signals, whether each is an input of the block (held over its steps),
    the block's step as a multiple of the base step, and how a held port is held over a step
    (:func:`cosim.coupling.hold_rule`: ``zoh``, the default, ``extrapolate1``, ``extrapolate2``,
    ``trapezoid`` or ``end``; :func:`plan_bonds` sets it from the master's coupling scheme)."""

    block: str
    effort: tuple[str, ...]
    flow: tuple[str, ...]
    effort_slots: tuple[int, ...]
    flow_slots: tuple[int, ...]
    effort_held: bool
    flow_held: bool
    ratio: int = 1
    effort_hold: str = "zoh"
    flow_hold: str = "zoh"


@dataclass(frozen=True)
class Bond:
    """A power bond ``name`` from side ``a`` (delivers) to side ``b`` (receives)."""

    name: str
    a: BondSide
    b: BondSide


def _side(
    master: Any, ref_e: str, ref_f: str, key: str, where: Callable[..., str]
) -> tuple[BondSide | None, list[str]]:
    """Resolve one side's effort and flow references; its problems."""
    problems: list[str] = []
    found: dict[str, tuple[str, list[str], list[int], bool]] = {}
    for what, ref in (("effort", ref_e), ("flow", ref_f)):
        try:
            bname, port = parse_port_ref(ref)
        except errors.WiringError as exc:
            problems.append(f"{where(key, what)}: {exc}")
            continue
        block = master.system.blocks.get(bname)
        if block is None:
            problems.append(
                f"{where(key, what)}: no block '{bname}' (blocks: {', '.join(sorted(master.system.blocks))})"
            )
            continue
        outs = resolve_ports(list(block.outputs), port)
        ins = resolve_ports(list(block.inputs), port)
        if outs is not None:
            slots = [master.names.index(f"{bname}.{p}") for p in outs]
            found[what] = (bname, outs, slots, False)
        elif ins is not None:
            pos = {p: i for i, p in enumerate(block.inputs)}
            slots = [int(master.in_slots[bname][pos[p]]) for p in ins]
            found[what] = (bname, ins, slots, True)
        else:
            problems.append(f"{where(key, what)}: block '{bname}' has no input or output '{port}'")
    if problems:
        return None, problems
    be, pe, se, he = found["effort"]
    bf, pf, sf, hf = found["flow"]
    if be != bf:
        problems.append(
            f"{where(key)}: effort '{ref_e}' and flow '{ref_f}' are ports of different blocks ('{be}', '{bf}'): "
            "a side of a bond is one block's port"
        )
    if len(pe) != len(pf):
        problems.append(
            f"{where(key)}: effort '{ref_e}' has {len(pe)} elements and flow '{ref_f}' {len(pf)}: they must be equal"
        )
    if problems:
        return None, problems
    ratio = int(master.ratio.get(be, 1))
    return BondSide(be, tuple(pe), tuple(pf), tuple(se), tuple(sf), he, hf, ratio), []


def plan_bonds(
    master: Any, spec: Mapping[str, Mapping[str, Mapping[str, str]]], where: Callable[..., str] | None = None
) -> tuple[list[Bond], list[str]]:
    """The bonds of a scenario's ``bonds:`` section on a laid-out master, and every problem found.

    ``spec`` is ``{name: {a: {effort, flow}, b: {effort, flow}}}`` of port references
    (``block.port``, a whole array port ``block.F`` for ``F[1]..``); ``where(*keys)`` names a key
    in a problem (default ``bonds.NAME.a.effort``).

    Examples
    --------
    >>> from cosim.blocks import FunctionBlock
    >>> from cosim.master import Master
    >>> from cosim.system import System
    >>> src = FunctionBlock("src", 0.1, {"F": 1}, {"v": 1}, lambda t, u: {"v": 1.0})
    >>> m = Master(System([src]), 0.1)
    >>> bonds, problems = plan_bonds(m, {"p": {"a": {"effort": "src.F", "flow": "src.v"},
    ...                                      "b": {"effort": "src.F", "flow": "src.w"}}})
    >>> problems
    ["bonds.p.b.flow: block 'src' has no input or output 'w'"]
    """
    wh = where or (lambda *keys: "bonds." + ".".join(str(k) for k in keys))
    bonds: list[Bond] = []
    problems: list[str] = []
    for name, sides in spec.items():
        got: dict[str, BondSide] = {}

        def here(*keys: Any, name: str = name) -> str:
            return wh(name, *keys)

        for key in ("a", "b"):
            side_spec = sides.get(key) or {}
            side, bad = _side(master, str(side_spec.get("effort", "")), str(side_spec.get("flow", "")), key, here)
            problems.extend(bad)
            if side is not None:
                got[key] = side
        if len(got) == 2:
            if len(got["a"].effort) != len(got["b"].effort):
                problems.append(
                    f"{wh(name)}: side a has {len(got['a'].effort)} elements and side b {len(got['b'].effort)}: "
                    "they must be equal"
                )
                continue
            bonds.append(Bond(str(name), got["a"], got["b"]))
    if master.coupling.connections == "bonds" or not spec:
        problems.extend(coupled_inputs(master, bonds)[1])  # 'bonds' with none declared
    coupled = coupled_inputs(master, bonds)[0] if bonds else set()
    rule = hold_rule(master.coupling)
    planned = []
    for bond in bonds:
        held_as: list[BondSide] = []
        for key, side in (("a", bond.a), ("b", bond.b)):
            holds: dict[str, str] = {}
            # a block without advance (a Python block) takes its inputs at its communication points only
            sees = type(master.system.blocks[side.block]).advance is not Block.advance
            for what, held, ports in (("effort", side.effort_held, side.effort), ("flow", side.flow_held, side.flow)):
                on = [f"{side.block}.{p}" in coupled for p in ports] if held else [False]
                if any(on) and not all(on):
                    problems.append(
                        f"{wh(bond.name, key, what)}: the coupling scheme applies to some of its elements only "
                        f"({', '.join(p for p, o in zip(ports, on) if o)}): list all of them or none in "
                        "simulation.coupling.connections"
                    )
                holds[f"{what}_hold"] = rule if all(on) and sees else "zoh"
            held_as.append(replace(side, effort_hold=holds["effort_hold"], flow_hold=holds["flow_hold"]))
        planned.append(Bond(bond.name, held_as[0], held_as[1]))
    return planned, problems


def attach_bonds(master: Any, bonds: Sequence[Bond]) -> None:
    """Let the KPIs of ``master``'s runs measure ``bonds`` (:class:`~cosim.observe.kpi.FullRateRecorder`
    reads them with :func:`bonds_of`); nothing is measured, and nothing costs, without bonds."""
    master.bonds = list(bonds)


def bonds_of(master: Any) -> list[Bond]:
    """The bonds attached to ``master`` (:func:`attach_bonds`); none by default."""
    return list(getattr(master, "bonds", None) or ())


class _SideMeter:
    """Streams one side's energy on its block's own steps (the state carried across chunks)."""

    def __init__(self, side: BondSide, h: float, lo: int) -> None:
        self.side = side
        m = len(side.effort)
        self.m = m
        self.e = slice(lo, lo + m)
        self.f = slice(lo + m, lo + 2 * m)
        self.H = side.ratio * h
        # the held ports a scheme changes: (columns in (e, f), the rule)
        self.rules = [
            (sl, rule)
            for sl, held, rule in (
                (slice(0, m), side.effort_held, side.effort_hold),
                (slice(m, 2 * m), side.flow_held, side.flow_hold),
            )
            if held and rule != "zoh"
        ]
        self.back = np.zeros((0, 2 * m))  # up to 2 (e, f) at the step starts before prev (extrapolation)
        self.prev: np.ndarray | None = None  # (e, f) at the last step start seen
        self.n_starts = 0  # step starts seen (the extrapolation's history grows with them)
        self.energy = 0.0
        self.exchanged = 0.0

    def _held(self, seq: np.ndarray, first: int) -> np.ndarray:
        """(e, f) as the block held them over each step ``seq[s] -> seq[s + 1]``, ``s >= first``."""
        x0 = seq[first:-1].copy()
        n = x0.shape[0]
        for sl, rule in self.rules:
            if rule in ("trapezoid", "end"):
                end = seq[first + 1 :, sl]
                x0[:, sl] = 0.5 * (x0[:, sl] + end) if rule == "trapezoid" else end
                continue
            order = int(rule[-1])
            # step start s is the block's (g + 1)-th, g = its global index: it has min(g + 1, order + 1) points
            g = self.n_starts - seq.shape[0] + np.arange(first, first + n)
            for points in range(1, order + 2):
                rows = np.flatnonzero(np.minimum(g + 1, order + 1) == points)
                if rows.size == 0:
                    continue
                w = extrapolation_weights(points)
                s = rows + first
                x0[rows, sl] = sum(w[i] * seq[s - i, sl] for i in range(points))
        return x0

    def update(self, k: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Power at each row; energy and ``int |P|`` so far at each row (held at the last step start)."""
        e, f = rows[:, self.e], rows[:, self.f]
        power = np.einsum("ij,ij->i", e, f)
        due = np.flatnonzero(k % self.side.ratio == 0)
        ef = np.concatenate((e[due], f[due]), axis=1)
        if self.prev is not None:
            ef = np.concatenate((self.prev[None, :], ef))
        m = self.m
        de = np.zeros(0)
        dw = np.zeros(0)
        self.n_starts += due.size
        if ef.shape[0] >= 2:
            e1, f1 = ef[1:, :m], ef[1:, m:]
            if self.rules:
                seq = np.concatenate((self.back, ef))
                held = self._held(seq, self.back.shape[0])
            else:
                held = ef[:-1]
            e0, f0 = held[:, :m], held[:, m:]
            p_plus = np.einsum("ij,ij->i", e0, f0)
            p_minus = np.einsum(
                "ij,ij->i", e0 if self.side.effort_held else e1, f0 if self.side.flow_held else f1
            )  # what the block saw just before its next step: a held input is still the value it stepped with
            de = 0.5 * self.H * (p_plus + p_minus)
            dw = 0.5 * self.H * (np.abs(p_plus) + np.abs(p_minus))
        if self.rules and ef.shape[0]:
            self.back = np.concatenate((self.back, ef[:-1]))[-2:]
        # the totals at each element of ef (a carried step start holds the carried totals)
        totals_e = np.concatenate(([self.energy], self.energy + np.cumsum(de)))
        totals_w = np.concatenate(([self.exchanged], self.exchanged + np.cumsum(dw)))
        carried = 1 if self.prev is not None else 0
        # per row: the totals at the last step start at or before it
        idx = np.maximum(np.searchsorted(due, np.arange(rows.shape[0]), side="right") - 1 + carried, 0)
        out_e, out_w = totals_e[idx], totals_w[idx]
        if ef.shape[0]:
            self.prev = ef[-1].copy()
        self.energy, self.exchanged = float(totals_e[-1]), float(totals_w[-1])
        return power, out_e, out_w


class BondMeter:
    """The bonds' powers and energies, streamed from chunks of the master's signals.

    :attr:`slots` are the signals it reads (per bond: ``e_a, f_a, e_b, f_b``), :attr:`names` the
    columns :meth:`update` returns (per bond ``bonds.NAME.P_a``, ``P_b``, ``E_a``, ``E_b``,
    ``exchanged``: the powers at the row, the energies and the exchanged energy of the steps
    completed by then). Energies count whole steps of each side's block.

    Examples
    --------
    >>> side = BondSide("x", ("F",), ("v",), (0,), (1,), False, False)
    >>> meter = BondMeter([Bond("p", side, side)], h=0.5, t0=0.0)
    >>> rows = np.array([[1.0, 2.0], [3.0, 2.0], [3.0, 4.0]])    # e, f at t = 0, 0.5, 1
    >>> cols = meter.update(np.array([0.0, 0.5, 1.0]), np.concatenate((rows, rows), axis=1))
    >>> cols[:, 2].tolist()                                       # E_a: trapezoid of e f = 2, 6, 12
    [0.0, 2.0, 6.5]
    """

    def __init__(self, bonds: Sequence[Bond], h: float, t0: float) -> None:
        self.bonds = list(bonds)
        self.h, self.t0 = float(h), float(t0)
        slots: list[int] = []
        self._sides: list[tuple[_SideMeter, _SideMeter]] = []
        for bond in self.bonds:
            pair = []
            for side in (bond.a, bond.b):
                pair.append(_SideMeter(side, self.h, len(slots)))
                slots.extend(side.effort_slots + side.flow_slots)
            self._sides.append((pair[0], pair[1]))
        self.slots = np.asarray(slots, dtype=np.intp)
        self.names = [f"{PREFIX}{b.name}.{c}" for b in self.bonds for c in _COLUMNS]

    def update(self, t: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The bond columns ``(n, len(names))`` of a chunk: ``rows`` are ``signals[slots]`` at the times ``t``."""
        k = np.rint((np.asarray(t) - self.t0) / self.h).astype(np.int64)
        out = np.empty((rows.shape[0], len(self.names)))
        for j, (sa, sb) in enumerate(self._sides):
            pa, ea, wa = sa.update(k, rows)
            pb, eb, wb = sb.update(k, rows)
            c = j * len(_COLUMNS)
            out[:, c], out[:, c + 1], out[:, c + 2], out[:, c + 3] = pa, pb, ea, eb
            out[:, c + 4] = 0.5 * (wa + wb)
        return out


def bond_kpis(record: Any) -> dict[str, dict[str, float]]:
    """``{bond: {energy_a_J, energy_b_J, residual_J, residual_relative, exchanged_J, peak_power_W}}``
    from a record holding the bond columns (:attr:`BondMeter.names`); empty without them.

    ``residual_J = energy_b_J - energy_a_J`` (energy the coupling created; negative: lost),
    ``residual_relative = residual_J / exchanged_J`` (``nan`` when nothing was exchanged),
    ``peak_power_W`` the largest ``|P_a|`` or ``|P_b|`` at a macro step.

    Examples
    --------
    >>> from cosim.master import Result
    >>> names = [f"bonds.p.{c}" for c in ("P_a", "P_b", "E_a", "E_b", "exchanged")]
    >>> r = Result(names, np.array([0.0, 1.0]), np.array([[0, 0, 0, 0, 0], [2.0, -3.0, 1.0, 1.5, 1.25]]))
    >>> bond_kpis(r)["p"]["residual_J"], bond_kpis(r)["p"]["residual_relative"], bond_kpis(r)["p"]["peak_power_W"]
    (0.5, 0.4, 3.0)
    """
    names = [n for n in record.names if n.startswith(PREFIX) and n.endswith(".P_a")]
    out: dict[str, dict[str, float]] = {}
    for n in names:
        bond = n[len(PREFIX) : -len(".P_a")]
        col = {c: record[f"{PREFIX}{bond}.{c}"] for c in _COLUMNS}
        if col["E_a"].size == 0:
            out[bond] = dict.fromkeys(BOND_KPIS, float("nan"))
            continue
        ea, eb, w = float(col["E_a"][-1]), float(col["E_b"][-1]), float(col["exchanged"][-1])
        out[bond] = {
            "energy_a_J": ea,
            "energy_b_J": eb,
            "residual_J": eb - ea,
            "residual_relative": (eb - ea) / w if w > 0 else float("nan"),
            "exchanged_J": w,
            "peak_power_W": float(max(np.max(np.abs(col["P_a"])), np.max(np.abs(col["P_b"])))),
        }
    return out
