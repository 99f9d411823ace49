"""cosim, the co-simulation engine: FMU and Python blocks, systems, the master loop, scenarios, logs.

The public API is importable from the package root (loaded on first use, so ``import cosim``
stays cheap)::

    from cosim import FmuBlock, FunctionBlock, interconnect, simulate, simulate_scenario

See ``cosim/README.md`` (section "Python API").
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> the module that defines it.
_EXPORTS = {
    # building systems
    "Block": "blocks",
    "PythonBlock": "blocks",
    "FunctionBlock": "blocks",
    "FmuBlock": "fmu_block",
    "System": "system",
    "interconnect": "api",
    "simulate": "api",
    "simulate_scenario": "api",
    # running them
    "Master": "master",
    "Event": "master",
    "Result": "master",
    "Scenario": "scenario",
    "load_scenario": "scenario",
    "parse_scenario": "scenario",
    "run_scenario": "run",
    "RunOutcome": "run",
    "validate_scenarios": "run",
    "inspect_fmu": "fmu_file",
    "check_fmu": "fmu_file",
    # extending them
    "register_controller": "registry",
    "make_controller": "registry",
    "register_kpis": "kpi",
    "compute_kpis": "kpi",
    "register_block_type": "signals",
    # errors
    "CosimError": "errors",
    "FmuError": "errors",
    "ScenarioError": "errors",
    "ConnectionError": "errors",
    "AlgebraicLoopError": "errors",
    "NumericalError": "errors",
    "StepError": "errors",
    "OutputError": "errors",
    "Interrupted": "errors",
    "TerminationRequested": "errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'cosim' has no attribute '{name}'")
    value = getattr(importlib.import_module(f"cosim.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
