"""Controllability and stabilizability by the Popov-Belevitch-Hautus test, with a rank tolerance.

The Krylov matrix ``[B, AB, ..., A^(n-1) B]`` of a 14-state model with frequencies from 0 to
24 rad/s spans 20 orders of magnitude and its numerical rank means little.  The PBH test asks,
at each eigenvalue ``lambda`` of ``A``, whether ``[A - lambda I, B]`` has full row rank ``n``;
the number of its singular values below ``rtol * ||[A, B]||`` is the number of modes at
``lambda`` that no input reaches.  The margin of each eigenvalue is its smallest singular value
relative to ``||[A, B]||``: a mode is uncontrollable when it is below ``rtol``, weakly
controllable when it is small.  The system is stabilizable when every uncontrollable mode has
``Re(lambda) < 0``.

The per-channel picture comes from the left eigenvectors ``w`` (``w^H A = lambda w^H``): the
modal input gain ``|w^H b_j| / (||w|| ||b_j||)`` says which inputs reach a mode (at rest: the
yaw only through ``tau_z``, the x-plane swings only through ``F_x``, the y-plane only through
``F_y``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PbhResult", "pbh"]


@dataclass(frozen=True)
class PbhResult:
    """Outcome of :func:`pbh`.

    Eigenvalues closer than the cluster tolerance (the degenerate x/y swing pairs, the yaw's
    Jordan block) are tested once, at their mean: the rank deficiency there counts how many
    independent eigenvectors of the cluster no input reaches.

    Attributes
    ----------
    controllable, stabilizable : bool
    eigenvalues : (n,) complex array
        Sorted by modulus.
    cluster : (n,) int array
        Cluster index of each eigenvalue.
    margins : (k,) array
        Per cluster: smallest singular value of ``[A - lambda I, B]`` over ``||[A, B]||``.
    deficiency : (k,) int array
        Per cluster: rank deficiency of ``[A - lambda I, B]`` (0: controllable there).
    centers : (k,) complex array
        Per cluster: the eigenvalue tested.
    modal_gains : (n, m) array
        ``|w^H b_j| / (||w|| ||b_j||)`` per eigenvalue and input.
    inputs : list of str
    rtol : float
    """

    controllable: bool
    stabilizable: bool
    eigenvalues: np.ndarray
    cluster: np.ndarray
    margins: np.ndarray
    deficiency: np.ndarray
    centers: np.ndarray
    modal_gains: np.ndarray
    inputs: list
    rtol: float

    @property
    def n_uncontrollable(self) -> int:
        """Independent eigenvectors no input reaches (PBH: a lower bound on the dimension of
        the uncontrollable subspace when a Jordan block is involved)."""
        return int(self.deficiency.sum())

    def uncontrollable(self) -> list[tuple[complex, int]]:
        """``(eigenvalue, deficiency)`` of every cluster with a rank deficiency."""
        return [(complex(c), int(d)) for c, d in zip(self.centers, self.deficiency) if d > 0]

    def as_dict(self) -> dict:
        """JSON-ready summary (clusters with ``Im >= 0``)."""
        rows = []
        for k, (c, mg, d) in enumerate(zip(self.centers, self.margins, self.deficiency)):
            if c.imag < 0:
                continue
            g = self.modal_gains[self.cluster == k].max(axis=0)
            rows.append(
                {
                    "re": float(c.real),
                    "im": float(c.imag),
                    "omega_rad_s": float(abs(c)),
                    "multiplicity": int(np.sum(self.cluster == k)),
                    "pbh_margin": float(mg),
                    "rank_deficiency": int(d),
                    "modal_gain": {n: float(v) for n, v in zip(self.inputs, g)},
                }
            )
        return {
            "method": "PBH: rank of [A - lambda I, B] at each eigenvalue cluster (SVD, tolerance rtol * ||[A, B]||)",
            "rtol": self.rtol,
            "controllable": self.controllable,
            "stabilizable": self.stabilizable,
            "n_uncontrollable": self.n_uncontrollable,
            "min_margin": float(self.margins.min()),
            "uncontrollable": [
                {"re": float(c.real), "im": float(c.imag), "deficiency": d} for c, d in self.uncontrollable()
            ],
            "eigenvalues": rows,
        }


def pbh(sys_or_A, B=None, *, rtol: float = 1e-9, cluster_tol: float = 1e-6, inputs=None) -> PbhResult:
    """PBH controllability and stabilizability of ``(A, B)`` (a StateSpace or two arrays).

    Parameters
    ----------
    rtol : float
        Singular values below ``rtol * ||[A, B]||`` count as zero.
    cluster_tol : float
        Eigenvalues closer than ``cluster_tol * max(1, max |lambda|)`` are one cluster.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [-4.0, 0.0]])
    >>> pbh(A, np.array([[0.0], [1.0]])).controllable
    True
    >>> r = pbh(np.diag([-1.0, 2.0]), np.array([[1.0], [0.0]]))   # the unstable mode unreachable
    >>> r.controllable, r.stabilizable, r.uncontrollable()
    (False, False, [((2+0j), 1)])
    """
    if B is None:
        A, B = np.asarray(sys_or_A.A, float), np.asarray(sys_or_A.B, float)
        inputs = inputs or list(sys_or_A.input_labels)
    else:
        A, B = np.asarray(sys_or_A, float), np.asarray(B, float)
    n, m = B.shape
    inputs = list(inputs) if inputs is not None else [f"u[{j + 1}]" for j in range(m)]
    scale = np.linalg.norm(np.hstack([A, B]), 2)
    lam, W = np.linalg.eig(A.T)  # left eigenvectors of A: columns of conj(W)
    order = np.lexsort((lam.imag, np.abs(lam)))
    lam, W = lam[order], W[:, order]
    tol = cluster_tol * max(1.0, float(np.abs(lam).max()))
    cluster = -np.ones(n, dtype=int)
    centers = []
    for i in range(n):
        if cluster[i] >= 0:
            continue
        near = (np.abs(lam - lam[i]) <= tol) & (cluster < 0)
        cluster[near] = len(centers)
        centers.append(lam[near].mean())
    centers = np.array(centers)
    margins = np.zeros(len(centers))
    defic = np.zeros(len(centers), dtype=int)
    for k, c in enumerate(centers):
        s = np.linalg.svd(np.hstack([A - c * np.eye(n), B]), compute_uv=False)
        margins[k] = s[-1] / scale
        defic[k] = int(np.sum(s < rtol * scale))
    bn = np.linalg.norm(B, axis=0)
    bn[bn == 0] = 1.0
    gains = np.abs(W.T @ B) / (np.linalg.norm(W, axis=0)[:, None] * bn[None, :])
    unc = defic > 0
    stab = bool(np.all(centers[unc].real < -rtol * scale))
    return PbhResult(bool(not unc.any()), stab, lam, cluster, margins, defic, centers, gains, inputs, rtol)
