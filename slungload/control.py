"""Controller blocks: the laws of :mod:`controllers` as cosim Python blocks, by scenario name.

This is application glue (like :mod:`slungload.defaults`): the master and the blocks know nothing of
it, and :mod:`controllers` knows nothing of cosim.  A scenario names a law and, in ``gains``,
a gain preset plus overrides and options::

    controller:
      name: composite            # composite | superposition | osc | lqr
      step: 0.001
      gains: {preset: sim-pd, K_pm: [3000, 3000], slow: pd}
      nominal: {m_load: 1.4}     # the controller's nominal model (FMU parameter names)

Keys of ``gains`` that start with ``K_`` or name a gain of the preset are gains; ``preset`` picks
the preset (default per law in :data:`DEFAULT_PRESETS`); every other key is an option of the law.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from cosim import errors
from cosim.blocks import Block, PythonBlock

__all__ = ["DEFAULT_PRESETS", "LawBlock", "make_law_block", "composite", "superposition", "osc", "lqr"]

#: The preset a law uses when the scenario names none.
DEFAULT_PRESETS = {"composite": "sim-fl", "superposition": "sim-fl", "osc": "crane-osc",
                   "lqr": "lqr"}


class LawBlock(PythonBlock):
    """A control law in the loop: ``q``, ``qd`` (and the realized wrench ``u``) in, wrench out.

    ``u`` is the wrench the actuators realized over the last step and ``saturated`` their flag
    (the actuator's outputs of the same names): they reach the law through ``applied`` for
    anti-windup.  When nothing is connected to them they keep their start value NaN and the law
    is told nothing.
    """

    input_ports = {"q": 7, "qd": 7, "u": 3, "saturated": 1}
    output_ports = {"F_x": 1, "F_y": 1, "tau_z": 1}

    def __init__(self, name: str, step_size: float, law: Any) -> None:
        super().__init__(name, step_size, start={"u": math.nan, "saturated": math.nan})
        self.law = law
        self._started = False
        self._sat_slot = self.inputs.index("saturated")

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        u_real, sat = inputs["u"], inputs["saturated"]
        if self._started and not np.isnan(u_real).any():
            self.law.applied(u_real, None if sat != sat else bool(sat > 0.5))
        self._started = True
        u = self.law.step(t, inputs["q"], inputs["qd"], self.step_size)
        return {"F_x": float(u[0]), "F_y": float(u[1]), "tau_z": float(u[2])}

    def _call(self, t: float) -> None:
        # The hot path of :meth:`step` without the per-call dictionaries (ports are fixed).
        try:
            q, qd, u_real = self._in_view["q"], self._in_view["qd"], self._in_view["u"]
            if self._started and u_real[0] == u_real[0]:      # NaN: nothing connected
                sat = self.u[self._sat_slot]
                self.law.applied(u_real, None if sat != sat else bool(sat > 0.5))
            self._started = True
            self.y[:] = self.law.step(t, q, qd, self.step_size)
        except Exception as exc:  # name the block and the time, as every Python block does
            raise errors.StepError(t, self.name, f"{type(exc).__name__}: {exc}") from exc


def make_law_block(law: str, name: str, step: float, gains: Mapping[str, Any],
                   nominal: Mapping[str, Any]) -> Block:
    """Build the block of control law ``law`` (see the module docstring for ``gains``)."""
    from controllers import build_controller, preset_gains

    spec = dict(gains or {})
    preset = spec.pop("preset", DEFAULT_PRESETS[law])
    known = set(preset_gains(preset))
    gain_over = {k: v for k, v in spec.items() if k.startswith("K_") or k in known}
    options = {k: v for k, v in spec.items() if k not in gain_over}
    ctrl = build_controller(preset, dict(nominal) if nominal else None, law=law,
                            gains=gain_over, **options)
    return LawBlock(name, step, ctrl)


def _law_factory(law: str) -> Any:
    def factory(name: str, step: float, gains: Mapping[str, Any], nominal: Mapping[str, Any]) -> Block:
        return make_law_block(law, name, step, gains, nominal)

    factory.__name__ = factory.__qualname__ = law
    factory.__doc__ = f"The controller ``{law}`` of a scenario (:func:`make_law_block`)."
    return factory


# The factories the entry points of the group ``slungload.controllers`` name (pyproject.toml).
composite = _law_factory("composite")
superposition = _law_factory("superposition")
osc = _law_factory("osc")
lqr = _law_factory("lqr")
