"""Stability of a law in the loop at rest: the linearized closed loop, continuous and sampled.

The sampled loop is what the co-simulation runs: the plant linearized at rest, the law's
linearization held over one controller step (zero-order hold).  Two numbers say most of what
the studies need: the largest real part of the continuous closed loop, and the largest
``|z|`` of the sampled one (above 1: unstable at that controller rate, whatever the
continuous loop says), plus the *gain margin downwards*: the smallest factor ``k`` on the
whole wrench for which the loop is still stable, since a saturating actuator acts on the loop
as a reduced gain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RestLoop", "law_jacobian", "rest_loop"]


def law_jacobian(ctrl, eps: float = 1e-6) -> np.ndarray:
    """``K = du/dx`` (3x14) of a stateless law at rest, ``x = [q, qd]``, central differences.

    Examples
    --------
    >>> from controllers import build_controller
    >>> law_jacobian(build_controller("sim-fl")).shape
    (3, 14)
    """
    K = np.zeros((3, 14))
    for j in range(14):
        d = np.zeros(14)
        d[j] = eps
        K[:, j] = (np.asarray(ctrl(0.0, d[:7], d[7:])) - np.asarray(ctrl(0.0, -d[:7], -d[7:]))) / (2 * eps)
    return K


@dataclass(frozen=True)
class RestLoop:
    """The closed loop at rest: continuous eigenvalues, sampled ones, and the gain scan."""

    eig: np.ndarray          # continuous closed loop, 14
    eig_sampled: np.ndarray  # z of the ZOH loop at the controller step, 14
    dt: float
    scan: tuple              # ((k, max Re of A + k B K), ...)

    @property
    def max_real(self) -> float:
        """Largest real part of the continuous closed loop (1/s)."""
        return float(self.eig.real.max())

    @property
    def frequency(self) -> float:
        """|Im| of the continuous eigenvalue with the largest real part (rad/s)."""
        return float(abs(self.eig[np.argmax(self.eig.real)].imag))

    @property
    def fastest(self) -> float:
        """Largest |s| of the continuous closed loop (rad/s)."""
        return float(np.abs(self.eig).max())

    @property
    def max_z(self) -> float:
        """Largest |z| of the sampled loop (above 1: unstable at this controller rate)."""
        return float(np.abs(self.eig_sampled).max())

    @property
    def min_stable_gain(self) -> float | None:
        """Smallest scanned factor on the wrench down to which the loop stays stable (None: not at 1)."""
        best = None
        for k, re in self.scan:
            if re >= 0:
                break
            best = k
        return best


def rest_loop(plant_params, ctrl, dt: float,
              gains=(1.0, 0.5, 0.2, 0.1, 0.05)) -> RestLoop:
    """Linearize plant (``plant_params``: FMU parameter names) and law ``ctrl`` at rest.

    ``gains`` are the factors on the whole wrench scanned for :attr:`RestLoop.min_stable_gain`
    (descending).

    Examples
    --------
    >>> from controllers import build_controller
    >>> loop = rest_loop({}, build_controller("sim-fl"), 1e-3)
    >>> loop.max_real < 0, loop.max_z < 1
    (True, True)
    """
    from scipy.linalg import expm

    from fmus.plant.twin import PlantTwin

    A, B = PlantTwin(plant_params).linearize()
    K = law_jacobian(ctrl)
    eig = np.linalg.eigvals(A + B @ K)
    big = np.zeros((17, 17))
    big[:14, :14], big[:14, 14:] = A, B
    E = expm(big * dt)
    eig_z = np.linalg.eigvals(E[:14, :14] + E[:14, 14:] @ K)
    scan = tuple((float(k), float(np.linalg.eigvals(A + k * B @ K).real.max())) for k in gains)
    return RestLoop(eig, eig_z, float(dt), scan)
