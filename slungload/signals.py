"""The crane operator's motion as a signal block: ``Shuttle`` (``python: shuttle`` in a scenario).

Declared to the engine under the entry-point group ``cosim.blocks`` (pyproject.toml).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from cosim.blocks import PythonBlock

__all__ = ["Shuttle", "make_shuttle"]


class Shuttle(PythonBlock):
    """A point shuttling back and forth along ``direction`` with a trapezoidal velocity profile.

    From rest at the origin it accelerates at ``a_max`` to ``v_max``, cruises, brakes to rest at
    ``distance``, dwells ``dwell`` seconds, and comes back the same way, ``cycles`` times (an
    operator driving a crane between two places as fast as it goes).  Outputs the position
    ``x``, velocity ``v`` and acceleration ``a`` (3-vectors); the motion starts at ``start``.
    Between block steps the acceleration is the one at the step's start (zero-order hold).

    Examples
    --------
    >>> b = Shuttle("s", 0.01, distance=2.0, v_max=1.0, a_max=0.5)
    >>> round(b.profile(2.0)[0], 6), round(b.profile(4.0)[0], 6)    # end of ramp, cruising
    (1.0, 2.0)
    """

    output_ports = {"x": 3, "v": 3, "a": 3}

    def __init__(
        self,
        name: str,
        step_size: float,
        distance: float,
        v_max: float,
        a_max: float,
        dwell: float = 0.0,
        cycles: int = 1,
        start: float = 0.0,
        direction=(1.0, 0.0, 0.0),
    ) -> None:
        super().__init__(name, step_size)
        if not (distance > 0 and v_max > 0 and a_max > 0 and dwell >= 0 and cycles >= 1):
            raise ValueError("shuttle needs distance, v_max, a_max > 0, dwell >= 0, cycles >= 1")
        d = np.asarray(direction, dtype=float)
        if d.shape != (3,) or not np.linalg.norm(d) > 0:
            raise ValueError(f"direction must be a non-zero 3-vector, got {direction!r}")
        self.dir = d / np.linalg.norm(d)
        self.distance, self.v_max, self.a_max = float(distance), float(v_max), float(a_max)
        self.dwell, self.cycles, self.start = float(dwell), int(cycles), float(start)
        t_ramp = self.v_max / self.a_max
        if self.a_max * t_ramp**2 > self.distance:  # never reaches v_max: triangular
            t_ramp = (self.distance / self.a_max) ** 0.5
            self.v_max = self.a_max * t_ramp
        self.t_ramp = t_ramp
        self.t_cruise = (self.distance - self.a_max * t_ramp**2) / self.v_max
        self.t_move = 2.0 * t_ramp + self.t_cruise

    def _leg(self, tau: float):
        """(s, v, a) along one leg of length ``distance`` at time ``tau`` into it."""
        a, tr, tc = self.a_max, self.t_ramp, self.t_cruise
        if tau <= 0.0:
            return 0.0, 0.0, 0.0
        if tau < tr:
            return 0.5 * a * tau**2, a * tau, a
        if tau < tr + tc:
            return 0.5 * a * tr**2 + self.v_max * (tau - tr), self.v_max, 0.0
        if tau < self.t_move:
            r = self.t_move - tau
            return self.distance - 0.5 * a * r**2, a * r, -a
        return self.distance, 0.0, 0.0

    def profile(self, t: float):
        """(s, v, a) along the direction at time ``t``."""
        tau = t - self.start
        period = 2.0 * (self.t_move + self.dwell)
        if tau <= 0.0 or tau >= self.cycles * period:
            return (0.0, 0.0, 0.0)
        tau = tau % period
        half = self.t_move + self.dwell
        if tau < half:
            return self._leg(tau)
        s, v, a = self._leg(tau - half)
        return self.distance - s, -v, -a

    def step(self, t: float, inputs: Mapping[str, Any]) -> Mapping[str, Any]:
        s, v, a = self.profile(t)
        return {"x": s * self.dir, "v": v * self.dir, "a": a * self.dir}


def make_shuttle(name: str, step: float, options: Mapping[str, Any]) -> Shuttle:
    """The factory of ``python: shuttle`` (options are the keyword arguments of :class:`Shuttle`)."""
    return Shuttle(name, step, **options)
