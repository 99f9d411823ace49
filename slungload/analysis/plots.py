"""PNG figures of an analysis: pole maps with the direction of the shift, sweeps, broken loops.

Drawn with matplotlib's Agg backend (no display needed); every function takes what
:func:`~slungload.analysis.report.analyze` produced and writes one file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["write_plots", "pole_map", "open_loop_sweeps", "loop_bode", "loop_nyquist"]

_CLASS_STYLE = {"slow": ("tab:blue", "o"), "medium-fast": ("tab:orange", "s"), "fast": ("tab:red", "^")}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: Path) -> Path:
    """Lay out ``fig``, write it to ``path`` (PNG, 120 dpi), close it; returns ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _tracks(points):
    """Eigenvalue tracks along a sweep (Im >= 0), matched step to step by assignment."""
    from scipy.optimize import linear_sum_assignment

    sets = [np.array([complex(e["re"], e["im"]) for e in p["eigenvalues"]]) for p in points]
    n = min(len(s) for s in sets)
    tracks = [sets[0][:n].copy()]
    for s in sets[1:]:
        prev = tracks[-1]
        cost = np.abs(prev[:, None] - s[None, :])
        r, c = linear_sum_assignment(cost)
        nxt = np.empty(n, dtype=complex)
        nxt[r] = s[c]
        tracks.append(nxt)
    return np.array(tracks)  # (n_points, n)


def pole_map(report: dict, path: Path, *, re_min: float = -3.0) -> Path | None:
    """Fig 15: closed-loop eigenvalues near the imaginary axis as the plant's load grows, with an
    arrow along each track (light to heavy) and the nominal loop's eigenvalues."""
    sw = (report.get("sweeps") or {}).get("m_load")
    cl = report.get("closed_loop")
    if not sw or not cl:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 6))
    pts = sw["points"]
    T = _tracks(pts)
    loads = np.array([p["value"] for p in pts])
    cmap = plt.get_cmap("viridis")
    cnorm = plt.matplotlib.colors.LogNorm(loads.min(), loads.max())
    for j in range(T.shape[1]):
        tr = T[:, j]
        if tr.real.min() < re_min:
            continue
        ax.plot(tr.real, tr.imag, "-", color="0.75", lw=0.8, zorder=1)
        ax.scatter(tr.real, tr.imag, c=loads, cmap=cmap, norm=cnorm, s=14, zorder=2)
        k = max(1, len(tr) - 4)
        ax.annotate(
            "",
            xy=(tr[-1].real, tr[-1].imag),
            xytext=(tr[k - 1].real, tr[k - 1].imag),
            arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.2},
            zorder=3,
        )
    nom = np.array([complex(e["re"], e["im"]) for e in cl["eigenvalues"] if e["im"] >= 0])
    nom = nom[nom.real >= re_min]
    ax.plot(nom.real, nom.imag, "x", color="tab:red", ms=8, label="nominal plant (model = plant)")
    ax.axvline(0.0, color="k", lw=0.8)
    lim = sw["largest_stable"]
    title = f"{report.get('scenario')}: load {loads.min():g} -> {loads.max():g} kg, nominal model 1.4 kg"
    if lim.get("limit") is not None:
        title += f"\nlargest stable load {lim['limit']:.4g} kg"
    ax.set(xlabel="Re (1/s)", ylabel="Im (rad/s)", title=title)
    fig.colorbar(plt.cm.ScalarMappable(norm=cnorm, cmap=cmap), ax=ax, label="plant load m_load (kg)")
    ax.legend(loc="upper left")
    ax.grid(alpha=0.3)
    return _save(plt, fig, path)


def open_loop_sweeps(report: dict, path: Path) -> Path | None:
    """Open-loop frequencies against L1, L3 and the hook mass, marked by time-scale class."""
    sw = (report.get("sweeps") or {}).get("open_loop")
    if not sw:
        return None
    plt = _plt()
    fig, axes = plt.subplots(1, len(sw), figsize=(5 * len(sw), 4.2), squeeze=False)
    for ax, (name, s) in zip(axes[0], sw.items()):
        seen = set()
        for p in s["points"]:
            for m in p["modes"]:
                if m["neutral"] or m["plane"] == "y":  # each x/y pair once
                    continue
                col, mk = _CLASS_STYLE[m["class"]]
                lab = m["class"] if m["class"] not in seen else None
                seen.add(m["class"])
                ax.plot(p["value"], m["omega_rad_s"], mk, color=col, label=lab)
        ax.set(
            xlabel=f"{name} ({'kg' if name.startswith('m_') else 'm'})",
            ylabel="omega (rad/s)",
            yscale="log",
            title=f"open-loop modes vs {name}",
        )
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    return _save(plt, fig, path)


def loop_bode(loops: dict, path: Path, omega=None) -> Path | None:
    """Bode magnitude and phase of the loop broken at each wrench channel (others closed)."""
    import control

    if not loops:
        return None
    plt = _plt()
    w = np.logspace(-2, 4, 3000) if omega is None else omega
    fig, (am, ap) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for (ch, L), ls in zip(loops.items(), ("-", "--", "-.", ":")):
        H = np.asarray(control.frequency_response(L, w).complex).reshape(-1)
        am.loglog(w, np.abs(H), ls, label=ch)
        ap.semilogx(w, np.degrees(np.unwrap(np.angle(H))), ls, label=ch)
    am.axhline(1.0, color="k", lw=0.8)
    ap.axhline(-180.0, color="k", lw=0.8)
    am.set(ylabel="|L(j omega)|", title="loops broken at the wrench (negative feedback, L = -K P)")
    ap.set(xlabel="omega (rad/s)", ylabel="phase (deg)")
    for a in (am, ap):
        a.grid(alpha=0.3, which="both")
        a.legend()
    return _save(plt, fig, path)


def loop_nyquist(loops: dict, path: Path) -> Path | None:
    """Nyquist plots of the broken loops (python-control's, large values compressed)."""
    import warnings

    import control

    if not loops:
        return None
    plt = _plt()
    fig, axes = plt.subplots(1, len(loops), figsize=(5 * len(loops), 4.8), squeeze=False)
    for ax, (ch, L) in zip(axes[0], loops.items()):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "encirclements do not match": poles on the axis
            resp = control.nyquist_response(L, omega_limits=(1e-3, 1e4), omega_num=4000)
            resp.plot(ax=ax)
        ax.set_title(
            f"Nyquist, loop broken at {ch} (others closed)\n|L| > 15 drawn compressed onto the outer circle",
            fontsize=10,
        )
    return _save(plt, fig, path)


def write_plots(analysis, out_dir: Path) -> list[Path]:
    """Every figure of ``analysis`` into ``out_dir``; returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rep, sysm = analysis.report, analysis.systems
    made = [
        pole_map(rep, out / "pole_map_load.png"),
        open_loop_sweeps(rep, out / "open_loop_sweeps.png"),
        loop_bode(sysm.get("loops") or {}, out / "loops_bode.png"),
        loop_nyquist(sysm.get("loops") or {}, out / "loops_nyquist.png"),
    ]
    return [p for p in made if p is not None]
