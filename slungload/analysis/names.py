"""The signal names of the linear models: FMU variable names, so the labels match everywhere."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fmus.plant.contract import N_Q, WIND_INPUTS, WRENCH

__all__ = [
    "N_Q",
    "Q_NAMES",
    "QD_NAMES",
    "STATE_NAMES",
    "WRENCH",
    "DISTURBANCES",
    "ALL_INPUTS",
    "JOINT_GROUPS",
    "named_ss",
]

#: Joint angles and rates, as the plant FMU names its outputs (and its start values q_start[i]).
Q_NAMES = tuple(f"q[{i}]" for i in range(1, N_Q + 1))
QD_NAMES = tuple(f"qd[{i}]" for i in range(1, N_Q + 1))
STATE_NAMES = Q_NAMES + QD_NAMES
#: The plant FMU's other inputs (world axes); ``N_Q`` and the wrench ``WRENCH`` are the contract's.
DISTURBANCES = tuple(f"{base}[{i}]" for base in (*WIND_INPUTS.values(), "a_suspension") for i in (1, 2, 3))
ALL_INPUTS = WRENCH + DISTURBANCES
#: The paper's time scales by joint (Section II.A, eq 2): 0-based joint indices.
JOINT_GROUPS = {"slow": (0, 1, 2), "fast": (3, 4), "medium-fast": (5, 6)}


def named_ss(
    A,
    B,
    C=None,
    D=None,
    *,
    states: Sequence[str] = STATE_NAMES,
    inputs: Sequence[str] = WRENCH,
    outputs: Sequence[str] | None = None,
    name: str = "plant",
):
    """A ``control.StateSpace`` with named signals (outputs default to the states, C = I).

    Examples
    --------
    >>> sys = named_ss([[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]], states=["q[1]", "qd[1]"],
    ...                inputs=["F_x"])
    >>> sys.output_labels
    ['q[1]', 'qd[1]']
    """
    import control

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    if C is None:
        C = np.eye(A.shape[0])
        outputs = list(states) if outputs is None else outputs
    C = np.asarray(C, dtype=float).reshape(-1, A.shape[0])
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.asarray(D, dtype=float)
    return control.ss(A, B, C, D, states=list(states), inputs=list(inputs), outputs=list(outputs), name=name)
