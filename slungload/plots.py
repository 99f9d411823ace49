"""PNG plots of a run: joint angles by time scale, the wrench, the motor forces (matplotlib, Agg)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

__all__ = ["plot_run"]

_GROUPS = (("slow: q1, q2, q3", (0, 1, 2)), ("fast: q4, q5", (3, 4)), ("medium-fast (load): q6, q7", (5, 6)))


def _series(result: Any, name: str):
    return result[name] if name in result else None


def plot_run(
    result: Any, path: str | Path | BinaryIO, title: str = "", metadata: Mapping[str, str] | None = None
) -> Path | BinaryIO | None:
    """Write the plots of ``result`` (a :class:`~cosim.master.Result`) to ``path`` (PNG; a path
    or a binary file), with ``metadata`` as PNG text chunks.

    Panels: the joint angles grouped by time scale, the commanded and realized wrench, and the
    motor forces, each when the run recorded them.  Returns the path, or None when there is
    nothing to plot.

    Examples
    --------
    >>> from cosim.master import Result
    >>> import numpy as np, tempfile, os
    >>> r = Result(["plant.q[1]"], np.linspace(0, 1, 11), np.zeros((11, 1)))
    >>> plot_run(r, os.path.join(tempfile.mkdtemp(), "p.png")).suffix
    '.png'
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.time
    if t.size == 0:
        return None
    q = _series(result, "plant.q")
    panels = []
    if q is not None:
        for label, idx in _GROUPS:
            cols = [i for i in idx if i < q.shape[1]]
            if cols:
                panels.append((label, "rad", [(f"q{i + 1}", q[:, i]) for i in cols]))
    wrench = [(f"commanded {n}", _series(result, f"controller.{n}")) for n in ("F_x", "F_y", "tau_z")]
    wrench += [
        (f"realized {n}", s[:, i])
        for i, n in enumerate(("F_x", "F_y", "tau_z"))
        for s in [_series(result, "actuator.u")]
        if s is not None
    ]
    wrench = [(n, s) for n, s in wrench if s is not None]
    if wrench:
        panels.append(("wrench", "N, N m", wrench))
    motors = _series(result, "actuator.F_motor")
    if motors is not None:
        panels.append(("motor forces", "N", [(f"F{i + 1}", motors[:, i]) for i in range(motors.shape[1])]))
    if not panels:
        return None
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.2 * len(panels)), sharex=True, squeeze=False)
    for ax, (label, unit, lines) in zip(axes[:, 0], panels):
        for name, series in lines:
            ax.plot(t, np.ravel(series), lw=1.0, label=name, ls="--" if name.startswith("realized") else "-")
        realized = [np.ravel(x) for n, x in lines if n.startswith("realized")]
        if realized:  # the command can be far beyond what the motors give: scale to what they do
            lim = 1.25 * max(float(np.max(np.abs(r))) for r in realized) or 1.0
            peak = max(float(np.max(np.abs(np.ravel(x)))) for n, x in lines)
            if peak > lim:
                ax.set_ylim(-lim, lim)
                ax.text(0.01, 0.05, f"commanded peak {peak:.4g} (clipped)", transform=ax.transAxes, fontsize=7)
        ax.set_ylabel(unit)
        ax.set_title(label, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=min(len(lines), 6), loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = path if hasattr(path, "write") else Path(path)  # type: ignore[arg-type]
    fig.savefig(out, dpi=90, format="png", metadata=dict(metadata or {}))
    plt.close(fig)
    return out
