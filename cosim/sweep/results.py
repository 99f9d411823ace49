"""A sweep's results: the table (parquet, CSV), the summary (markdown) and the plots (matplotlib)."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["flatten", "results_table", "stability", "write_plots", "write_summary", "write_tables"]

#: Columns of every results table besides the axes and the KPIs.
FIXED = ("case", "status", "expect_ok", "expect_failed", "error", "wall_s", "log", "id", "run_id")


def flatten(kpis: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested KPI mappings as dotted columns (``response_time_s.q1``); lists stay whole.

    Examples
    --------
    >>> flatten({"stable": True, "peak_rad": {"q1": 0.1}})
    {'stable': True, 'peak_rad.q1': 0.1}
    """
    out: dict[str, Any] = {}
    for k, v in kpis.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, name + "."))
        else:
            out[name] = v
    return out


def results_table(axis_columns: list[str], records: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """One row per record, in case order: ``case``, the axes, ``status``, the KPIs, the rest.

    KPI columns are those of the runs' ``kpis.json`` (flattened), in the order they first
    appear; a KPI a run did not produce is empty (null). ``expect_ok`` says whether every
    ``expect:`` of the run's scenario held (empty without any), ``expect_failed`` lists those
    that did not. ``run_id`` is the id the run wrote into its files (fresh for every run, so it is
    not compared across campaigns).
    """
    recs = sorted(records, key=lambda r: int(r["index"]))
    kpi_cols: list[str] = []
    rows = []
    for r in recs:
        k = flatten(r.get("kpis") or {})
        for c in k:
            if c not in kpi_cols and c not in axis_columns and c not in FIXED:
                kpi_cols.append(c)
        rows.append((r, k))
    cols = [
        "case",
        *axis_columns,
        "status",
        *kpi_cols,
        "expect_ok",
        "expect_failed",
        "error",
        "wall_s",
        "log",
        "id",
        "run_id",
    ]
    data: dict[str, list[Any]] = {c: [] for c in cols}
    for r, k in rows:
        vals = r.get("values") or {}
        data["case"].append(int(r["index"]))
        for c in axis_columns:
            data[c].append(vals.get(c))
        data["status"].append(r["status"])
        for c in kpi_cols:
            v = k.get(c)
            data[c].append(v if not isinstance(v, list) else repr(v))
        ex = r.get("expect") or []
        data["expect_ok"].append(all(e["passed"] for e in ex) if ex else None)
        data["expect_failed"].append("; ".join(e["text"] for e in ex if not e["passed"]) or None)
        data["error"].append(r.get("error"))
        data["wall_s"].append(float(r.get("wall_s") or 0.0))
        data["log"].append(r.get("log"))
        data["id"].append(r["id"])
        data["run_id"].append(r.get("run_id"))
    df = pd.DataFrame({c: pd.Series(v, dtype=_dtype(v)) for c, v in data.items()}, columns=cols)
    return df


def _dtype(values: list[Any]) -> str:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return "boolean"
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "Int64"
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "float64"
    return "object" if not present or not all(isinstance(v, str) for v in present) else "string"


def stability(df: pd.DataFrame) -> pd.Series:
    """Each run's class, by the names of ``kpis.json`` (:data:`cosim.observe.kpi.CLASSES`:
    ``diverged``, ``unstable``, ``marginal``, ``undecided``, ``stable``).

    The run's ``stability`` KPI when it has one (a run that failed keeps the class its KPIs gave
    it: ``diverged`` when it grew before failing); else its ``stable`` KPI (``True``: ``stable``,
    ``False``: ``unstable``, a string: the class itself); ``undecided`` for a run without either
    (it crashed or could not be set up, or its system has no stability KPI).

    Examples
    --------
    >>> df = pd.DataFrame({"status": ["ok", "error", "crashed"], "stability": ["stable", "diverged", None]})
    >>> list(stability(df))
    ['stable', 'diverged', 'undecided']
    """
    out = []
    none = [None] * len(df)
    st_col = df["stability"] if "stability" in df.columns else none
    b_col = df["stable"] if "stable" in df.columns else none
    for klass, st in zip(st_col, b_col):
        if isinstance(klass, str) and klass:
            out.append(klass)
        elif isinstance(st, (bool, np.bool_)):
            out.append("stable" if st else "unstable")
        elif isinstance(st, str) and st:
            out.append(st)
        else:
            out.append("undecided")
    return pd.Series(out, index=df.index, name="class")


def _atomic(path: Path, write: Any) -> None:
    tmp = path.with_name(path.name + ".part")
    write(tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_tables(df: pd.DataFrame, out: Path) -> list[Path]:
    """``results.csv`` and ``results.parquet`` (pyarrow), each replaced atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    csv, parquet = out / "results.csv", out / "results.parquet"
    _atomic(csv, lambda p: df.to_csv(p, index=False))
    table = pa.Table.from_pandas(df, preserve_index=False)
    _atomic(parquet, lambda p: pq.write_table(table, p))
    return [csv, parquet]


def _numeric(df: pd.DataFrame, cols: Iterable[str]) -> list[str]:
    return [
        c
        for c in cols
        if c in df.columns
        and pd.api.types.is_numeric_dtype(df[c])
        and not pd.api.types.is_bool_dtype(df[c])
        and df[c].notna().any()
    ]


def kpi_columns(df: pd.DataFrame, axis_columns: list[str]) -> list[str]:
    """The KPI columns of a results table."""
    return [c for c in df.columns if c not in FIXED and c not in axis_columns]


def write_summary(
    name: str,
    df: pd.DataFrame,
    axis_columns: list[str],
    out: Path,
    bisections: list[dict[str, Any]] | None = None,
    total: int | None = None,
    note: str = "",
) -> Path:
    """``summary.md``: counts by status and class, the stable fraction, per-axis shares, KPI ranges."""
    cls = stability(df)
    n = len(df)
    lines = [f"# Sweep `{name}`", ""]
    if total is not None and total != n:
        lines += [f"**{n} of {total} runs done** (resume with `--resume`).", ""]
    if note:
        lines += [note, ""]
    lines += ["| status | runs |", "|---|---|"]
    lines += [f"| {s} | {c} |" for s, c in sorted(df["status"].value_counts().items())]
    lines += ["", "| class | runs |", "|---|---|"]
    counts = cls.value_counts()
    lines += [f"| {s} | {int(counts[s])} |" for s in sorted(counts.index, key=_class_rank)]
    frac = (cls == "stable").sum() / n if n else float("nan")
    lines += ["", f"Stable fraction: **{frac:.3f}** ({int((cls == 'stable').sum())} of {n} runs).", ""]
    ex = df["expect_ok"].dropna() if "expect_ok" in df.columns else pd.Series([], dtype=object)
    if len(ex):
        lines += [f"Every `expect:` of the scenario held in {int(ex.astype(bool).sum())} of {len(ex)} runs.", ""]
    for c in axis_columns:
        if c not in df.columns:
            continue
        vals = df[c]
        distinct = vals.dropna().unique()
        if 1 < len(distinct) <= 12:
            lines += [f"Stable share by `{c}`:", "", f"| {c} | runs | stable |", "|---|---|---|"]
            for v in sorted(distinct, key=lambda x: (str(type(x)), x)):
                sel = vals == v
                lines.append(f"| {v} | {int(sel.sum())} | {int((cls[sel] == 'stable').sum())} |")
            lines.append("")
    for b in bisections or []:
        at = ", ".join(f"`{k}` = {v}" for k, v in b["at"].items())
        lines.append(
            f"Bisection of `{b['key']}` in [{b['low']}, {b['high']}] to {b['tol']}"
            f"{' at ' + at if at else ''}: {b['result']} ({b['runs']} runs)."
        )
        lin = b.get("linear")
        if lin is not None:
            if "unavailable" in lin:
                lines.append(f"  Linear analysis: unavailable ({lin['unavailable']}).")
            elif lin.get("limit") is None:
                lines.append("  Linear analysis (eigenvalues at rest): unstable at the low end.")
            else:
                lines.append(
                    f"  Linear analysis (eigenvalues at rest): largest stable {lin['limit']:.6g}"
                    f"{' (stable to the high end)' if lin.get('stable_to_end') else ''}."
                )
    if bisections:
        lines.append("")
    num = _numeric(df, kpi_columns(df, axis_columns))
    if num and n:
        lines += ["| KPI | min | median | max | runs with a value |", "|---|---|---|---|---|"]
        for c in num:
            v = df[c].dropna().astype(float)
            lines.append(f"| {c} | {v.min():.6g} | {v.median():.6g} | {v.max():.6g} | {len(v)} |")
        lines.append("")
    if "stability_reason" in df.columns:
        why = df.loc[cls == "undecided", "stability_reason"].dropna()
        if len(why):
            lines += ["Why undecided (first 5 distinct):", ""]
            lines += [f"- {r}" for r in list(dict.fromkeys(str(r) for r in why))[:5]]
            lines.append("")
    bad = df[df["status"] != "ok"]
    if len(bad):
        lines += ["Failed runs (first 10):", ""]
        for _, r in bad.head(10).iterrows():
            err = str(r["error"]).splitlines()[0] if r["error"] is not None else ""
            lines.append(f"- case {r['case']} ({r['status']}): {err}")
        lines.append("")
    path = out / "summary.md"
    _atomic(path, lambda p: p.write_text("\n".join(lines) + "\n", encoding="utf-8"))
    return path


def _class_rank(c: str) -> tuple[int, str]:
    from cosim.observe.kpi import CLASSES

    return (CLASSES.index(c) if c in CLASSES else len(CLASSES), c)


#: Marker and colour of each class in the plots (the names of ``kpis.json``).
_STYLE = {
    "stable": ("o", "tab:green"),
    "marginal": ("^", "tab:orange"),
    "undecided": ("s", "tab:gray"),
    "unstable": ("x", "tab:red"),
    "diverged": ("X", "black"),
}


def write_plots(
    df: pd.DataFrame, axis_columns: list[str], out: Path, spec: Mapping[str, Any] | None = None, random: bool = False
) -> list[Path]:
    """The stability map over two axes, KPI histograms (random campaigns), each KPI against each axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = dict(spec or {})
    if not len(df):
        return []
    cls = stability(df)
    axes_num = _numeric(df, axis_columns)
    kpis = [k for k in (spec.get("kpis") or _numeric(df, kpi_columns(df, axis_columns))) if k in df.columns]
    kpis = _numeric(df, kpis)[:12]
    files: list[Path] = []
    m = spec.get("map") or ({"x": axes_num[0], "y": axes_num[1]} if len(axes_num) >= 2 else None)
    if m is not None and m["x"] in df.columns and m["y"] in df.columns:
        fig, ax = plt.subplots(figsize=(6, 5))
        color = m.get("color")
        sc = None
        for c in sorted(set(cls)):
            sel = cls == c
            marker, col = _STYLE.get(c, ("^", "tab:orange"))
            if color in df.columns and c != "diverged":
                sc = ax.scatter(
                    df.loc[sel, m["x"]],
                    df.loc[sel, m["y"]],
                    c=df.loc[sel, color].astype(float),
                    marker=marker,
                    cmap="viridis",
                    label=c,
                )
            else:
                ax.scatter(df.loc[sel, m["x"]], df.loc[sel, m["y"]], marker=marker, color=col, label=c)
        if sc is not None:
            fig.colorbar(sc, ax=ax, label=color)
        ax.set_xlabel(m["x"])
        ax.set_ylabel(m["y"])
        ax.set_title("stability map")
        ax.legend()
        files.append(out / "stability_map.png")
        fig.savefig(files[-1], dpi=100)
        plt.close(fig)
    if random and kpis:
        files.append(
            _panels(plt, kpis, out / "kpi_histograms.png", lambda ax, k: ax.hist(df[k].dropna().astype(float), bins=20))
        )
    for a in axes_num[:8]:

        def scatter(ax: Any, k: str, a: str = a) -> None:
            for c in sorted(set(cls)):
                sel = cls == c
                marker, col = _STYLE.get(c, ("^", "tab:orange"))
                ax.scatter(df.loc[sel, a], df.loc[sel, k], marker=marker, color=col, s=14, label=c)
            ax.set_xlabel(a)

        if kpis:
            safe = "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in a)
            files.append(_panels(plt, kpis, out / f"kpi_vs_{safe}.png", scatter))
    return files


def _panels(plt: Any, kpis: list[str], path: Path, draw: Any) -> Path:
    cols = min(3, len(kpis))
    rows = int(np.ceil(len(kpis) / cols))
    fig, axs = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows), squeeze=False)
    for ax, k in zip(axs.flat, kpis):
        draw(ax, k)
        ax.set_title(k, fontsize=9)
    for ax in list(axs.flat)[len(kpis) :]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
