"""The study report (``slungload report``): every study scenario run, our numbers beside the paper's.

Project glue, like :mod:`cosim.defaults`: it reads the ``paper:`` section of each scenario (the
published figures), runs the scenario, and writes ``report.md`` with a figure per study.  The
explanations of the differences are written here once and filled with the measured numbers.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .run import RunOutcome, run_scenario
from .scenario import Scenario, load_scenario

__all__ = ["Study", "run_studies", "render_report", "write_report"]

#: Motor model of eq 9: the fitted polynomial rises only up to this thrust (N).
F_PEAK_EQ9 = 12.96


@dataclass
class Study:
    """One scenario and what its run produced."""

    scenario: Scenario
    outcome: RunOutcome | None
    error: str | None = None

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def kpis(self) -> dict[str, Any]:
        return self.outcome.kpis if self.outcome is not None else {}

    @property
    def paper(self) -> dict[str, Any]:
        return self.scenario.data.get("paper") or {}

    @property
    def passed(self) -> bool:
        return self.outcome is not None and self.outcome.ok


def run_studies(folder: str | Path, out: str | Path, only: str | None = None,
                progress: Callable[[str], None] | None = None) -> list[Study]:
    """Run every scenario of ``folder`` (whose name contains ``only``) into ``out/runs/<name>``.

    A scenario that fails to set up or run is kept with its error, so the report shows it.
    """
    studies = []
    for path in sorted(Path(folder).glob("*.yaml")):
        sc = load_scenario(path)
        if only and only not in sc.name:
            continue
        if progress:
            progress(sc.name)
        try:
            outcome = run_scenario(sc, Path(out) / "runs" / sc.name, plots=True)
            studies.append(Study(sc, outcome))
        except Exception as exc:  # noqa: BLE001 - a failed study is reported, not fatal
            studies.append(Study(sc, getattr(exc, "outcome", None), f"{type(exc).__name__}: {exc}"))
    return studies


def _f(x: Any, fmt: str = ".3g") -> str:
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return format(x, fmt) if np.isfinite(x) else "–"
    return str(x)


def _get(d: dict, path: str) -> Any:
    for key in path.split("."):
        if not isinstance(d, dict) or key not in d:
            return None
        d = d[key]
    return d


def _pair(st: Study, path: str, fmt: str = ".3g") -> str:
    ours, paper = _get(st.kpis, path), _get(st.paper.get("kpis") or {}, path)
    return f"{_f(ours, fmt)} / {_f(paper, fmt)}" if paper is not None else _f(ours, fmt)


def _initial_command(st: Study) -> float | None:
    r = st.outcome.result if st.outcome is not None else None
    if r is None or r.time.size == 0 or "controller.F_x" not in r:
        return None
    return float(np.hypot(r["controller.F_x"][0], r["controller.F_y"][0]))


def _clamped_fraction(st: Study) -> float | None:
    r = st.outcome.result if st.outcome is not None else None
    if r is None or "actuator.omega_clamped" not in r or r.time.size == 0:
        return None
    return float(np.mean(r["actuator.omega_clamped"] > 0.5))


def _table2(studies: list[Study]) -> list[str]:
    rows = [s for s in studies if s.name.startswith("table2_") or s.name.startswith("beyond_")]
    out = ["## Table II: stabilization KPIs (ours / paper)", "",
           "| run | response q6 (s) | response q7 (s) | peak q6 (rad) | peak q7 (rad) | energy metric | "
           "max motor force (N) | saturated | initial \\|F\\| command (N) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for s in rows:
        label = s.paper.get("source", s.name).replace("Table II, ", "")
        out.append(f"| {label} | {_pair(s, 'response_time_s.q6')} | {_pair(s, 'response_time_s.q7')} | "
                   f"{_pair(s, 'peak_rad.q6', '.3f')} | {_pair(s, 'peak_rad.q7', '.3f')} | "
                   f"{_pair(s, 'energy_metric', '.0f')} | {_f(s.kpis.get('max_motor_force_N'), '.1f')} | "
                   f"{_f(s.kpis.get('saturated_fraction'), '.2%')} | {_f(_initial_command(s), '.0f')} |")
    return out + [""]


def _table3(studies: list[Study]) -> list[str]:
    by = {s.name: s for s in studies}
    out = ["## Table III: omnidirectional 8-rotor vs planar 6-rotor platform (ours / paper)", "",
           "| run | response q6 (s) | response q7 (s) | peak q6 (rad) | peak q7 (rad) | energy metric | "
           "energy vs planar: ours | paper |", "|---|---|---|---|---|---|---|---|"]
    paper_ratio = {"1": "+17.19 %", "2": "+151.8 %"}
    for k in ("1", "2"):
        omni = by.get(f"table3_s{k}_omni")
        planar = by.get(f"table2_s{k}_ca")
        if omni is None:
            continue
        ratio = None
        if planar is not None and planar.kpis.get("energy_metric") and omni.kpis.get("energy_metric"):
            ratio = omni.kpis["energy_metric"] / planar.kpis["energy_metric"] - 1.0
        out.append(f"| S{k} (CA) | {_pair(omni, 'response_time_s.q6')} | {_pair(omni, 'response_time_s.q7')} | "
                   f"{_pair(omni, 'peak_rad.q6', '.3f')} | {_pair(omni, 'peak_rad.q7', '.3f')} | "
                   f"{_pair(omni, 'energy_metric', '.0f')} | {_f(ratio, '+.1%')} | {paper_ratio[k]} |")
    return out + [""]


def _all_studies(studies: list[Study]) -> list[str]:
    out = ["## Every study", "",
           "| scenario | what | expectations | stable | response q6 / q7 (s) | max motor force (N) | "
           "energy metric | real-time factor |", "|---|---|---|---|---|---|---|---|"]
    for s in studies:
        if s.outcome is None:
            out.append(f"| {s.name} | {s.scenario.data.get('description', '')} | **did not run**: "
                       f"{s.error} | | | | | |")
            continue
        exp = s.outcome.expectations
        n_ok = sum(o.passed for o in exp)
        verdict = f"{n_ok}/{len(exp)} pass" if exp else "none"
        if exp and n_ok < len(exp):
            verdict = f"**{verdict}**"
        rt = s.outcome.result.timing.as_dict().get("realtime_factor")
        k = s.kpis
        out.append(f"| [{s.name}](figures/{s.name}.png) | {s.scenario.data.get('description', '')} | {verdict} | "
                   f"{_f(k.get('stable'))} | {_f(_get(k, 'response_time_s.q6'))} / "
                   f"{_f(_get(k, 'response_time_s.q7'))} | {_f(k.get('max_motor_force_N'), '.1f')} | "
                   f"{_f(k.get('energy_metric'), '.0f')} | {_f(rt, '.1f')} |")
    failed = [(s, o) for s in studies if s.outcome is not None for o in s.outcome.expectations if not o.passed]
    if failed:
        out += ["", "Expectations that fail (kept failing on purpose: they state what the paper reports "
                "and we do not reproduce; see the explanations):", ""]
        out += [f"- `{s.name}`: {o.text}" for s, o in failed]
    return out + [""]


def _hook_modes() -> list[str]:
    from fmus.plant.generated import plant_model as gen
    from fmus.plant.twin import PlantParams, mode_frequencies

    out = ["| hook mass (kg) | swing-mode frequencies at rest (rad/s) |", "|---|---|"]
    for m in (0.0, 0.5, 2.0, 10.0):
        p = PlantParams(m_hook=m)
        M0, K0 = (np.array(x).reshape(7, 7) for x in gen.rest_modes(p.vector(), [p.g]))
        w = mode_frequencies(M0, K0)[1::2]
        out.append(f"| {m:g} | {', '.join(f'{x:.2f}' for x in w)} |")
    return out


def render_report(studies: list[Study]) -> str:
    """The markdown of the report (figures are referenced as ``figures/<name>.png``)."""
    by = {s.name: s for s in studies}
    cmds = [c for c in (_initial_command(s) for s in studies if s.name.startswith("table2_")) if c]
    clamped = [(s.name, f) for s in studies for f in [_clamped_fraction(s)] if f]
    lines = ["# slungload: the studies of Das et al. (T-ASE 2025) reproduced", "",
             "Generated by `slungload report`: every scenario under `scenarios/` was run "
             "(plant, actuator map and controller FMUs/blocks at 1 kHz unless the scenario says "
             "otherwise); each figure is `figures/<scenario>.png`, each run's log, KPIs and timing "
             "are under `runs/<scenario>/`. KPIs are defined in the README.", ""]
    lines += _table2(studies) + _table3(studies) + _all_studies(studies)
    lines += ["## Known facts, checked", ""]
    if cmds:
        lines.append(f"- **The command at t = 0 is far beyond the motors.** With the paper's gains the "
                     f"commanded horizontal force at t = 0 is {min(cmds):.0f} to {max(cmds):.0f} N in the "
                     "Table II runs, while six 20 N motors give at most about 40 N along x. The "
                     "actuators therefore saturate at the start (the `saturated` column), although "
                     "the paper says the forces stay below 20 N: its Simulink model must have "
                     "limited the command in a way it does not describe, or reported the motors "
                     "after the first instants.")
    lines.append(f"- **Eq 9 is not monotonic.** The fitted polynomial rises up to F = {F_PEAK_EQ9} N and "
                 "falls above it (omega(20 N) = 436 < omega(0) = 979.5). The actuator FMU clamps F at "
                 "the peak for omega and flags it, so eq 34 is distorted whenever a motor is above "
                 "12.96 N" + (": " + ", ".join(f"`{n}` {f:.1%} of the time" for n, f in clamped[:8])
                              if clamped else "") + ".")
    lines += ["- **A hook mass moves the fast mode a lot** (default plant, hook mass varied):", ""]
    lines += _hook_modes() + [""]
    lines += ["## Where we differ from the paper, and why", "",
              "- **Response time.** The paper's \"within 1 % of its final equilibrium state\" is "
              "empty for an equilibrium at zero. We use a band of 1 % of the joint's largest "
              "excursion over the run, logged at 50 Hz; a tighter band than the paper's figures "
              "suggest, so our response times are longer. We keep one definition for every run "
              "and do not tune it to match.",
              "- **Peak.** The largest |q| after the joint first crosses zero (the overshoot), as "
              "the paper defines it; for S2's q6 the paper's 0.107 rad exceeds the initial 0.1 rad, "
              "which our overshoot never does with these gains.",
              "- **Energy metric.** Eq 34 summed at the 1 ms communication step with the clamped "
              "eq 9; the saturated start dominates it (the first second holds most of it), so "
              "how the paper limited the start changes it directly.",
              "- **Model.** Cables are uniform slender rods; the paper's Simulink model is not "
              "published (rod inertia, hook, damping unknown). We use no joint damping.",
              "- **Omnidirectional platform.** The held F_z, tau_x, tau_y are weighted (x100) rather "
              "than hard constraints; the 8 motors share the same 20 N limit. The paper's +151.8 % "
              "in S2 is not reproduced: with the same wrench command both platforms saturate the "
              "same way at the start, and the omni platform's extra energy comes from its tilted "
              "rotors' internal forces only.",
              "- **Heavy loads, indoor gains, crane.** Where a study fails its expectation the "
              "table above says so and its figure shows how; we keep the paper's claim as the "
              "expectation rather than weakening it.", ""]
    if "table2_s2_ca" in by and "beyond_lqr_s2" in by:
        a, b = by["table2_s2_ca"].kpis, by["beyond_lqr_s2"].kpis
        lines += ["## Beyond the paper", "",
                  f"The LQR on the 14-state linearization settles scenario 2 in "
                  f"{_f(_get(b, 'response_time_s.q6'))} s (q6) against {_f(_get(a, 'response_time_s.q6'))} s "
                  f"for CA, with motors at most {_f(b.get('max_motor_force_N'), '.1f')} N and an energy "
                  f"metric of {_f(b.get('energy_metric'), '.0f')} against {_f(a.get('energy_metric'), '.0f')}.", ""]
    return "\n".join(lines)


def write_report(folder: str | Path, out: str | Path, only: str | None = None,
                 progress: Callable[[str], None] | None = None) -> Path:
    """Run the studies of ``folder`` and write ``out/report.md`` with ``out/figures/*.png``."""
    out = Path(out)
    studies = run_studies(folder, out, only, progress)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    for s in studies:
        png = s.outcome.files.get("plots") if s.outcome is not None else None
        if png is not None:
            shutil.copyfile(png, figs / f"{s.name}.png")
    report = out / "report.md"
    report.write_text(render_report(studies) + "\n")
    summary = {s.name: {"passed": s.passed, "error": s.error, "kpis": s.kpis} for s in studies}
    (out / "report.json").write_text(json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n")
    return report
