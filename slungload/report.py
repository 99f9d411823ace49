"""The study report (``slungload report``): every study scenario run, our numbers beside the paper's.

Project glue, like :mod:`slungload.defaults`: it reads the ``paper:`` section of each scenario (the
published figures), runs the scenario, and writes ``report.md`` with a figure per study.  The
explanations of the differences are written here once and filled with the measured numbers.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from cosim.outputs import write_json
from cosim.run import RunOutcome, run_scenario
from cosim.scenario import Scenario, load_scenario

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
           "| scenario | what | expectations | stability | response q6 / q7 (s) | max motor force (N) | "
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
                   f"{_f(k.get('stability'))} | {_f(_get(k, 'response_time_s.q6'))} / "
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
    from fmus.plant.twin import N_Q, PlantParams, mode_frequencies

    out = ["| hook mass (kg) | swing-mode frequencies at rest (rad/s) |", "|---|---|"]
    for m in (0.0, 0.5, 2.0, 10.0):
        p = PlantParams(m_hook=m)
        M0, K0 = (np.array(x).reshape(N_Q, N_Q) for x in gen.rest_modes(p.vector(), [p.g]))
        w = mode_frequencies(M0, K0)[1::2]
        out.append(f"| {m:g} | {', '.join(f'{x:.2f}' for x in w)} |")
    return out



def _rest_loop(st: Study):
    """The study's law linearized at rest on the study's plant (:func:`~slungload.analysis.closed_loop.rest_loop`)."""
    from .analysis.closed_loop import rest_loop
    from .analysis.report import plant_params
    from .control import make_law_block

    data = st.scenario.data
    c = data.get("controller") or {}
    plant = plant_params(data)
    block = make_law_block(c["name"], "controller", c.get("step", 1e-3), c.get("gains") or {},
                           c.get("nominal") or {})
    return rest_loop(plant, block.law, c.get("step", 1e-3))


def _series(st: Study | None, name: str, after: float = -np.inf, before: float = np.inf):
    r = st.outcome.result if st is not None and st.outcome is not None else None
    if r is None or name not in r or r.time.size == 0:
        return None
    m = (r.time >= after) & (r.time <= before)
    return r[name][m] if m.any() else None


def _absmax(st, name, after=-np.inf, before=np.inf) -> float | None:
    x = _series(st, name, after, before)
    return float(np.max(np.abs(x))) if x is not None else None


def _sat(st, after=-np.inf, before=np.inf) -> float | None:
    x = _series(st, "actuator.saturated", after, before)
    return float(np.mean(x > 0.5)) if x is not None else None


def _omni_sentence(by: dict) -> str:
    parts = []
    for k, paper in (("1", "+17.19 %"), ("2", "+151.8 %")):
        omni, planar = by.get(f"table3_s{k}_omni"), by.get(f"table2_s{k}_ca")
        if omni is None or planar is None:
            continue
        eo, ep = omni.kpis.get("energy_metric"), planar.kpis.get("energy_metric")
        if eo and ep:
            parts.append(f"S{k}: ours {eo / ep - 1:+.1%} against the paper's {paper}")
    if not parts:
        return ""
    return ("Energy of the omnidirectional platform relative to the planar one: "
            + "; ".join(parts) + ". The difference is not explained by our runs; the paper does "
            "not give the omni platform's allocation or rotor tilt.")


def _study_differences(by: dict) -> list[str]:
    """One bullet per study the model does not reproduce, with the numbers of its run."""
    out = ["### Studies the model does not reproduce", ""]

    def loop(name):
        try:
            return _rest_loop(by[name])
        except Exception:  # noqa: BLE001 - an analysis that cannot run leaves the bullet out
            return None

    st = by.get("fig16_50kg_20N")
    if st is not None and (lp := loop(st.name)) is not None:
        out.append(
            f"- **Fig 16 (50 kg, 20 N).** Paper: saturates, marginally slower. Ours: "
            f"{_f(st.kpis.get('stability'))} (envelope rate "
            f"{_f(_get(st.kpis, 'stability_fit.rate_1_s'), '+.3f')} 1/s), saturated "
            f"{_f(st.kpis.get('saturated_fraction'), '.0%')} of "
            f"the time. At rest the loop's least damped mode ({lp.frequency:.0f} rad/s, the platform "
            f"swing against the load) has Re {lp.max_real:+.2f} 1/s, and the loop stays stable only "
            f"down to a factor {_f(lp.min_stable_gain)} on the wrench; saturation is such a gain "
            f"reduction, and the platform swing q5 grows from {_f(_absmax(st, 'plant.q[5]', 0, 5), '.3f')} "
            f"rad (first 5 s) to {_f(_absmax(st, 'plant.q[5]', 10), '.3f')} rad (after 10 s), a limit "
            "cycle. With 60 N motors (fig17_50kg_60N) the same set is stable.")
    st = by.get("fig17_100kg_120N")
    if st is not None and (lp := loop(st.name)) is not None:
        out.append(
            f"- **Fig 17 (100 kg, 120 N).** Paper: like the nominal response. Ours: linearly unstable "
            f"at rest, Re {lp.max_real:+.2f} 1/s at {lp.frequency:.0f} rad/s (sampled at 1 kHz: "
            f"|z| = {lp.max_z:.4f}); the motors are saturated {_f(_sat(st, 5, 10), '.0%')} of 5-10 s "
            f"while the oscillation grows, and then the yaw spins (|q3| up to "
            f"{_f(_absmax(st, 'plant.q[3]'), '.0f')} rad). Not a saturation effect.")
    st = by.get("fig18_50kg_tuned")
    if st is not None and (lp := loop(st.name)) is not None:
        v = by.get("fig18_50kg_tuned_kds65")
        v100 = by.get("fig18_100kg_tuned_kds65")
        out.append(
            f"- **Fig 18 (50 kg, V.G tuned set).** The printed yaw D gain 651 puts a pole at "
            f"{-lp.fastest:.0f} rad/s (651 over the platform's yaw inertia): the continuous loop is "
            f"stable (Re {lp.max_real:+.2f} 1/s) but at the 1 kHz controller rate the sampled loop has "
            f"|z| = {lp.max_z:.2f}; the yaw spins (|q3| up to {_f(_absmax(st, 'plant.q[3]'), '.0f')} "
            f"rad), saturated {_f(st.kpis.get('saturated_fraction'), '.1%')}. Read as 65.1 (the "
            "pattern of the other gains; ours): "
            f"{_f(v.kpis.get('stability') if v else None)} at 50 kg, "
            f"{_f(v100.kpis.get('stability') if v100 else None)} at 100 kg with 120 N.")
    for name, label in (("indoor_known_load", "1.4 kg"), ("indoor_unknown_load", "1.85 kg")):
        st = by.get(name)
        if st is not None and (lp := loop(name)) is not None:
            out.append(
                f"- **Indoor experiment, {label} (VI.A gains).** Paper: stable in the experiment. "
                f"Ours: unstable at rest, Re {lp.max_real:+.2f} 1/s "
                f"(at {lp.frequency:.1f} rad/s), mostly the load's swing q6 with q1; the 9 N motors "
                f"saturate {_f(st.kpis.get('saturated_fraction'), '.0%')} of the time and |q6| reaches "
                f"{_f(_absmax(st, 'plant.q[6]'), '.2f')} rad. The experiment's gains do not fit our "
                "model (whose parameters the paper says are the indoor system's); unexplained.")
    v = by.get("indoor_known_load_sim_pd")
    if v is not None:
        out.append(f"  The same set-up with the V.B PD gains (ours, indoor_known_load_sim_pd): "
                   f"{_f(v.kpis.get('stability'))}, q6 / q7 settle in {_f(_get(v.kpis, 'response_time_s.q6'))} / "
                   f"{_f(_get(v.kpis, 'response_time_s.q7'))} s, motors at most "
                   f"{_f(v.kpis.get('max_motor_force_N'), '.1f')} N.")
    unc = _absmax(by.get("crane_uncontrolled"), "plant.q[7]")
    for name in ("crane_osc_controlled", "crane_sensitivity_hook_5kg", "crane_sensitivity_hook_30kg",
                 "crane_osc_rotor_failure"):
        st = by.get(name)
        if st is not None and (lp := loop(name)) is not None:
            hook = (st.scenario.data.get("parameters") or {}).get("plant.m_hook")
            out.append(
                f"- **`{name}` (VI.B gains, hook {_f(hook)} kg).** Ours: unstable at rest, Re "
                f"{lp.max_real:+.2f} 1/s at {lp.frequency:.1f} rad/s (stable with the wrench scaled "
                f"down to {_f(lp.min_stable_gain)}); |q7| up to {_f(_absmax(st, 'plant.q[7]'), '.3f')} rad "
                f"against {_f(unc, '.3f')} rad uncontrolled, |q3| up to "
                f"{_f(_absmax(st, 'plant.q[3]'), '.2f')} rad, saturated "
                f"{_f(st.kpis.get('saturated_fraction'), '.0%')}.")
    v = by.get("crane_osc_stiff_load")
    if v is not None and (lp := loop(v.name)) is not None:
        out.append(f"  With K_pl = 200, K_dl = 20 (ours, crane_osc_stiff_load): Re {lp.max_real:+.3f} "
                   f"1/s at rest, |q7| up to {_f(_absmax(v, 'plant.q[7]'), '.3f')} rad, saturated "
                   f"{_f(v.kpis.get('saturated_fraction'), '.0%')}.")
    return out + [""] if len(out) > 2 else []

def _analysis_section(a: dict[str, Any] | None) -> list[str]:
    """The linear analysis of the default scenario (``slungload analyze``), summarized."""
    if not a:
        return []
    out = ["## Linear analysis of the default system (`analysis/analysis.json`)", "",
           "Open-loop modes at rest (exact linearization; each swing frequency is an x/y pair):", "",
           "| omega (rad/s) | zeta | class | dominant joints |", "|---|---|---|---|"]
    seen = set()
    for m in a["open_loop"]["modes"]:
        key = (round(m["omega_rad_s"], 6), m["class"])
        if key in seen:
            continue
        seen.add(key)
        out.append(f"| {m['omega_rad_s']:.4g} | {_f(m.get('zeta'))} | {m['class']} | "
                   f"{', '.join(m['dominant_joints'])} |")
    sep = a["open_loop"]["separation"]["ratios"]
    out += ["", "Time-scale separation: " + ", ".join(f"{k} {v:.2f}" for k, v in sep.items())
            + " (the composite design assumes well separated scales; medium-fast/slow below 3 is "
              "flagged).", ""]
    ctrl = a["open_loop"]["controllability"]
    out.append(f"- **Controllability (PBH):** {'controllable' if ctrl['controllable'] else 'not controllable'}"
               f" with the three wrench channels (smallest PBH margin {ctrl['min_margin']:.2g}); "
               "Section V.C says the rank condition fails. What holds is weaker: no single "
               "channel reaches every mode, and without tau_z the yaw is not stabilizable.")
    d = a["closed_loop"]["dominant"]
    law = (a["closed_loop"].get("controller") or {}).get("name", "default")
    out.append(f"- **Closed loop ({law}):** dominant pair "
               f"{d['re']:.4f} ± {d['im']:.3f}j (zeta {d['zeta']:.3f}), predicted 1 % settling "
               f"{d['settling_time_1pct_s']:.1f} s.")
    pr = a.get("prediction") or {}
    if pr:
        out.append(f"- **Prediction vs nonlinear run** (1 % of scenario 2): decay rate predicted "
                   f"{pr['predicted_decay_rate_1_s']:.4f} 1/s, measured {pr['modal_decay_rate_1_s']:.4f} "
                   f"(modal) / {pr['envelope_decay_rate_1_s']:.4f} (envelope).")
    mz = a["margins"]["with_zoh_delay"]["channels"]
    out.append("- **Margins with the 1 kHz hold as a 0.5 ms delay:** " + "; ".join(
        f"{ch}: PM {m['pm_deg']:.1f} deg, GM x{m['gm_upper']:.2f}, disk margin {m['disk_margin']:.2f}, "
        f"Ms {m['Ms']:.2f}" for ch, m in mz.items()) + ".")
    by_law = {law: v["largest_stable"] for law, v in (a["sweeps"].get("m_load_by_law") or {}).items()}
    if by_law:
        out.append("- **Fig 15 sweep** (plant load raised, the controller's model kept at 1.4 kg): "
                   "largest stable load " + ", ".join(
                       f"{law} {v['limit']:.1f} kg (the {v['crossing_mode']['class']} mode crosses at "
                       f"{v['crossing_mode']['omega_rad_s']:.0f} rad/s)" if v.get("crossing_mode") else
                       f"{law} > {v['limit']:.0f} kg" for law, v in by_law.items())
                   + "; the paper sees comparable responses up to 40 kg and high-frequency "
                     "oscillations beyond.")
    return out + ["", "Figures: `analysis/pole_map_load.png`, `analysis/open_loop_sweeps.png`, "
                  "`analysis/loops_bode.png`, `analysis/loops_nyquist.png`.", ""]


def _table2_rows(by: dict[str, Study]) -> list[Study]:
    return [st for name, st in sorted(by.items()) if name.startswith("table2_") and st.paper.get("kpis")]


def _response_sentence(by: dict[str, Study]) -> str:
    diffs = {st.name: [(_get(st.kpis, f"response_time_s.{j}") or np.nan)
                       - _get(st.paper["kpis"], f"response_time_s.{j}") for j in ("q6", "q7")]
             for st in _table2_rows(by)}
    if not diffs:
        return ""
    return ("Ours minus the paper's, q6 / q7: " + "; ".join(
        f"`{n}` {d[0]:+.2f} / {d[1]:+.2f} s" for n, d in diffs.items()) + ".")


def _is_pd(st: Study) -> bool:
    gains = (st.scenario.data.get("controller") or {}).get("gains") or {}
    return str(gains.get("preset", "")).startswith("sim-pd") or gains.get("slow") == "pd"


def _rel_range(pairs: list[tuple[float, float]]) -> tuple[float, float] | None:
    rel = [abs(o - p) / p for o, p in pairs if o is not None and p]
    return (min(rel), max(rel)) if rel else None


def _fl_gap(by: dict[str, Study]) -> list[str]:
    """Table II's FL response-time gap, with the numbers of the runs and the linear analysis."""
    rows = _table2_rows(by)
    fl = [st for st in rows if not _is_pd(st)]
    pd = [st for st in rows if _is_pd(st)]
    if not fl:
        return []
    joints = ("q6", "q7")

    def times(sts, src):
        return [v for st in sts for j in joints
                if (v := _get(st.kpis if src == "ours" else st.paper["kpis"], f"response_time_s.{j}")) is not None]

    ours_fl, paper_fl = times(fl, "ours"), times(fl, "paper")
    if not ours_fl or not paper_fl:
        return []
    out = [f"- **Response time: the FL gap is not explained.** Ours {min(ours_fl):.1f}-{max(ours_fl):.1f} s "
           f"for the FL rows of Table II against the paper's {min(paper_fl):.1f}-{max(paper_fl):.1f} s."]
    poles, hold = [], []
    for st in fl:
        try:
            lp = _rest_loop(st)
        except Exception:  # noqa: BLE001, S112 - an analysis that cannot run leaves the pole out
            continue
        poles.append((st.name, lp.max_real))
        hold.append(abs(math.log(lp.max_z) / lp.dt - lp.max_real))
    if poles:
        slowest = max(p for _, p in poles)
        fastest = min(p for _, p in poles)
        need = [math.log(100.0) / t for t in paper_fl]
        fits = [r for st in fl if (r := _get(st.kpis, "stability_fit.rate_1_s")) is not None]
        settle = [math.log(100.0) / -p for p in (fastest, slowest)]
        out.append(
            f"  With the paper's FL gains the slowest closed-loop pole of these rows has Re "
            f"{fastest:.3f} to {slowest:.3f} 1/s (linearized at rest; the runs' own envelopes decay at "
            + (f"{min(fits):.3f} to {max(fits):.3f} 1/s" if fits else "–")
            + f"): such a mode needs ln(100) / |Re| = {settle[0]:.1f} to {settle[1]:.1f} s to fall to "
            f"1 % of its amplitude, whatever the band is relative to. The paper's times would need "
            f"|Re| of {min(need):.2f} to {max(need):.2f} 1/s. The KPI definition does not explain the gap.")
    initial = [v for st in fl for j in joints if (v := _initial_band_time(st, j)) is not None]
    if initial:
        out.append(f"  With the band at 1 % of the initial value instead of the largest excursion: "
                   f"{min(initial):.1f}-{max(initial):.1f} s.")
    pr = _rel_range([(_get(st.kpis, f"response_time_s.{j}"), _get(st.paper["kpis"], f"response_time_s.{j}"))
                     for st in pd for j in joints])
    if pr:
        out.append(f"  The PD rows, same plant, same definition, match the paper within "
                   f"{pr[0]:.0%} to {pr[1]:.0%}.")
    ratios = {}
    for st in fl:
        for j in joints:
            o, p = _get(st.kpis, f"peak_rad.{j}"), _get(st.paper["kpis"], f"peak_rad.{j}")
            if o and p:
                ratios.setdefault(st.name.split("_")[1].upper(), []).append(o / p)
    peaks = "; ".join(f"{k} {min(v):.2f}-{max(v):.2f}" for k, v in sorted(ratios.items(), reverse=True))
    vals = _order_values(by)
    order = "; ".join(f"S2 {law} q6, FL / PD: ours {o_fl:.3f} / {o_pd:.3f}, the paper's {p_fl:.3f} / {p_pd:.3f}"
                      for law, (o_fl, o_pd, p_fl, p_pd) in vals)
    if peaks:
        out.append(f"  Our FL peaks over the paper's (q6, q7): {peaks}"
                   + (f", and the FL/PD ordering of the peaks is {'reversed' if _reversed(vals) else 'the same'} "
                      f"({order})" if vals else "") + ".")
    out.append(
        "  Tried, each without closing the gap: the plant against an independent multibody model "
        "(Pinocchio, `tests/fmus/plant/test_twin_vs_pinocchio.py`); the laws against direct "
        "transcriptions of eqs 13-20 (`tests/controllers/reference.py`); composite and "
        "superposition forms; ideal actuators instead of the saturating 20 N motors "
        "(`tests/controllers/test_timescale.py`: the same response times); the 1 kHz hold"
        + (f" (it moves the slowest pole by at most {max(hold):.1e} 1/s)" if hold else "")
        + "; the band relative to the largest excursion or to the initial value (above); "
        "`J_s^-T` against `J_s^-1` (the latter is unstable). The gap is unexplained by anything the "
        "paper gives: most likely its FL implementation or model differs in a way it does not "
        "publish.")
    return out


def _initial_band_time(st: Study, joint: str) -> float | None:
    """Response time of ``joint`` with the band at 1 % of its initial error (not its largest)."""
    from cosim.kpi import response_time

    r = st.outcome.result if st.outcome is not None else None
    eq = _get(st.kpis, f"equilibrium_rad.{joint}")
    name = f"plant.q[{joint[1:]}]"
    if r is None or eq is None or name not in r or r.time.size == 0:
        return None
    e = r[name] - eq
    return response_time(r.time, e, 0.01 * abs(e[0])) if e[0] != 0 else None


def _order_values(by: dict[str, Study]) -> list[tuple[str, tuple[float, float, float, float]]]:
    """``(law, (ours FL, ours PD, paper FL, paper PD))`` of q6's peak in scenario 2."""
    vals = []
    for law in ("ca", "sa"):
        a, b = by.get(f"table2_s2_{law}"), by.get(f"table2_s2_{law}_pd")
        if a is None or b is None or not a.paper.get("kpis") or not b.paper.get("kpis"):
            continue
        v = (_get(a.kpis, "peak_rad.q6"), _get(b.kpis, "peak_rad.q6"),
             _get(a.paper["kpis"], "peak_rad.q6"), _get(b.paper["kpis"], "peak_rad.q6"))
        if None not in v:
            vals.append((law.upper(), v))
    return vals


def _reversed(vals: list[tuple[str, tuple[float, float, float, float]]]) -> bool:
    """Whether, in every row, ours and the paper's order FL against PD differently."""
    return bool(vals) and all((o_fl < o_pd) != (p_fl < p_pd) for _, (o_fl, o_pd, p_fl, p_pd) in vals)


def _peak_sentence(by: dict[str, Study]) -> str:
    rows = _table2_rows(by)
    if not rows:
        return ""
    return ("Ours / the paper's for q6: " + "; ".join(
        f"`{st.name}` {_f(_get(st.kpis, 'peak_rad.q6'), '.3f')} / "
        f"{_f(_get(st.paper['kpis'], 'peak_rad.q6'), '.3f')}" for st in rows)
        + " (the paper's S2 CA value, 0.107 rad, exceeds the initial 0.1 rad).")


def _energy_sentence(by: dict[str, Study]) -> str:
    parts = []
    for st in _table2_rows(by):
        r = st.outcome.result if st.outcome is not None else None
        if r is None or "actuator.E_metric" not in r or r.time.size == 0:
            continue
        e = np.ravel(r["actuator.E_metric"])
        first = float(np.interp(1.0, r.time, e)) / e[-1] if e[-1] else np.nan
        parts.append(f"`{st.name}` {first:.0%} in the first second")
    if not parts:
        return ""
    return ("How much of the total the first second holds (the saturated start): "
            + "; ".join(parts) + ": how the paper limited the start changes the metric directly.")


def render_report(studies: list[Study], analysis: dict[str, Any] | None = None) -> str:
    """The markdown of the report (figures are referenced as ``figures/<name>.png``)."""
    by = {s.name: s for s in studies}
    cmds = [c for c in (_initial_command(s) for s in studies if s.name.startswith("table2_")) if c]
    clamped = [(s.name, f) for s in studies for f in [_clamped_fraction(s)] if f]
    lines = ["# slungload: the studies of Das et al. (T-ASE 2025) reproduced", "",
             "Generated by `slungload report`: every scenario under `scenarios/` was run "
             "(plant, actuator map and controller FMUs/blocks at 1 kHz unless the scenario says "
             "otherwise); each figure is `figures/<scenario>.png`, each run's log, KPIs and timing "
             "are under `runs/<scenario>/`. KPIs are defined in the README.", ""]
    lines += _table2(studies) + _table3(studies) + _all_studies(studies) + _analysis_section(analysis)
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
              "- **Response time (definition).** The paper's \"within 1 % of its final equilibrium "
              "state\" is empty for an equilibrium at zero. We use a band of 1 % of the joint's "
              "largest excursion about the run's own equilibrium, logged at 50 Hz, the same for "
              "every run, not tuned to match. " + _response_sentence(by),
              *_fl_gap(by),
              "- **Peak.** The largest |q - q_eq| after it first changes sign (the overshoot past "
              "the run's own equilibrium), as the paper defines it. " + _peak_sentence(by),
              "- **Energy metric.** Eq 34 summed at the 1 ms communication step with eq 9 clamped "
              "at its peak. " + _energy_sentence(by),
              "- **Model.** Cables are uniform slender rods; the paper's Simulink model is not "
              "published (rod inertia, hook, damping unknown). We use no joint damping.",
              "- **Omnidirectional platform.** The held F_z, tau_x, tau_y are weighted (x100) rather "
              "than hard constraints; the 8 motors share the same 20 N limit. " + _omni_sentence(by), ""]
    lines += _study_differences(by)
    if "table2_s2_ca" in by and "beyond_lqr_s2" in by:
        a, b = by["table2_s2_ca"].kpis, by["beyond_lqr_s2"].kpis
        lines += ["## Beyond the paper", "",
                  f"The LQR on the 14-state linearization settles scenario 2 in "
                  f"{_f(_get(b, 'response_time_s.q6'))} s (q6) against {_f(_get(a, 'response_time_s.q6'))} s "
                  f"for CA, with motors at most {_f(b.get('max_motor_force_N'), '.1f')} N and an energy "
                  f"metric of {_f(b.get('energy_metric'), '.0f')} against {_f(a.get('energy_metric'), '.0f')}.", ""]
    return "\n".join(lines)


def write_report(folder: str | Path, out: str | Path, only: str | None = None,
                 progress: Callable[[str], None] | None = None, analysis: bool = True) -> Path:
    """Run the studies of ``folder`` and write ``out/report.md`` with ``out/figures/*.png``
    (and, with ``analysis``, the linear analysis of the default system in ``out/analysis``)."""
    out = Path(out)
    studies = run_studies(folder, out, only, progress)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    for s in studies:
        png = s.outcome.files.get("plots") if s.outcome is not None else None
        if png is not None:
            shutil.copyfile(png, figs / f"{s.name}.png")
    linear = None
    if analysis:
        from .analysis import analyze, write_analysis

        write_analysis(analyze(None), out / "analysis")
        linear = json.loads((out / "analysis" / "analysis.json").read_text())
    report = out / "report.md"
    report.write_text(render_report(studies, linear) + "\n")
    summary = {s.name: {"passed": s.passed, "error": s.error, "kpis": s.kpis} for s in studies}
    write_json(out / "report.json", summary)
    return report
