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
    "FmuBlock": "fmi.block",
    "System": "system",
    "interconnect": "api",
    "simulate": "api",
    "simulate_scenario": "api",
    # running them
    "Master": "master",
    "Event": "master",
    "Result": "master",
    "Scenario": "scenario.load",
    "load_scenario": "scenario.load",
    "parse_scenario": "scenario.load",
    "run_scenario": "run.runner",
    "RunOutcome": "run.runner",
    "validate_scenarios": "run.runner",
    "inspect_fmu": "fmi.file",
    "check_fmu": "fmi.file",
    # extending them
    "register_controller": "scenario.registry",
    "make_controller": "scenario.registry",
    "register_kpis": "observe.kpi",
    "compute_kpis": "observe.kpi",
    "register_block_type": "scenario.signals",
    # errors
    "CosimError": "errors",
    "FmuError": "errors",
    "ScenarioError": "errors",
    "WiringError": "errors",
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
