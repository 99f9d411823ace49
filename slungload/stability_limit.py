"""The linear analysis' prediction of a bisected plant parameter's stability limit, beside the runs'."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from cosim import errors

__all__ = ["linear_limit"]


def linear_limit(
    scenario: Mapping[str, Any], key_path: tuple[Any, ...], low: float, high: float, num: int = 25
) -> dict[str, Any]:
    """The largest stable value of a plant parameter by the closed loop's eigenvalues at rest.

    The same answer format as the analysis' closed-loop sweeps (:func:`slungload.analysis.sweeps.
    closed_loop_sweep`: ``limit``, ``bracket``, ``stable_to_end``), on ``num`` log-spaced (or
    linear when ``low <= 0``) values in ``[low, high]`` bisected to ``rtol = 1e-4``, for the
    controller and plant parameters of ``scenario``. Only ``parameters.plant.*`` keys have one;
    for others, or when the analysis cannot linearize the scenario, ``{"unavailable": why}``.
    """
    if key_path[0] != "parameters" or not str(key_path[1]).startswith("plant."):
        return {"unavailable": "the linear analysis sweeps the plant's parameters only"}
    name = str(key_path[1]).split(".", 1)[1]
    try:
        from .analysis.report import controller_from_config, plant_params
        from .analysis.sweeps import closed_loop_sweep

        step = float((scenario.get("controller") or {}).get("step", scenario["simulation"].get("step", 1e-3)))
        ctrl = controller_from_config(scenario.get("controller"), step)
        if ctrl is None:
            return {"unavailable": "the scenario has no controller"}
        params = {k: v for k, v in plant_params(scenario).items() if k != name}
        values = np.geomspace(low, high, num) if low > 0 else np.linspace(low, high, num)
        res = closed_loop_sweep(ctrl, name, list(values), params)["largest_stable"]
    except (ImportError, errors.CosimError, ValueError, KeyError, np.linalg.LinAlgError) as exc:
        return {"unavailable": f"{type(exc).__name__}: {exc}"}
    return {k: res[k] for k in ("limit", "bracket", "stable_to_end") if k in res}
