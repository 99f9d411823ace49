"""The actuator-map FMUs' contracts: planar 6-rotor (eq 8) and omnidirectional 8-rotor (eq 35).

Both FMUs are built from the one C source ``actuator.c``; they differ only in these tables:
the number of motors N, the wrench rows W of the allocation matrix, which of those rows the
3-D command ``u_cmd = [F_x, F_y, tau_z]`` drives, and the default matrix and weights.

Every wrench port declares its unit element by element (``u_cmd``, ``u``: N, N, N.m; ``u_held``
``[F_z tau_x tau_y]``: N, N.m, N.m), each element being a scalar variable of its own in both the
FMI 2.0 and the FMI 3.0 description. ``omega_motor`` and ``E_metric`` declare none: eq 9's motor
command is the paper's "normalized speed signal", given without a unit.
"""

from __future__ import annotations

from fmus.contract import Contract, Internal, Var

__all__ = ["PLANAR6", "OMNI8", "A_PLANAR6", "A_OMNI8", "POLY_PAPER", "WRENCH_UNITS", "actuator_contract"]

#: The unit of each wrench row: [F_x F_y F_z tau_x tau_y tau_z].
WRENCH_UNITS = {"F_x": "N", "F_y": "N", "F_z": "N", "tau_x": "N.m", "tau_y": "N.m", "tau_z": "N.m"}
_ROWS = {3: ("F_x", "F_y", "tau_z"), 6: ("F_x", "F_y", "F_z", "tau_x", "tau_y", "tau_z")}

#: Eq 8: rows [F_x, F_y, tau_z], one column per motor.
A_PLANAR6 = (
    (1.0, 1.0, -0.5, -0.5, -0.5, -0.5),
    (0.0, 0.0, 0.86, 0.86, -0.86, -0.86),
    (0.4, -0.4, 0.4, -0.4, -0.4, 0.4),
)

#: Eq 35 as printed: one row per motor, columns [F_x, F_y, F_z, tau_x, tau_y, tau_z].
_A_OMNI8_PRINTED = (
    (0.56, -0.56, 0.60, 0.17, -0.17, -0.3),
    (-0.81, 0.0, 0.59, 0.23, 0.0, 0.3),
    (-0.56, -0.56, -0.60, -0.17, -0.17, 0.3),
    (0.0, 0.81, -0.59, 0.0, -0.23, -0.3),
    (-0.56, 0.56, 0.60, -0.17, 0.17, -0.3),
    (0.81, 0.0, 0.59, -0.23, 0.0, 0.3),
    (0.56, 0.56, -0.60, 0.17, 0.17, 0.3),
    (0.0, -0.81, -0.59, 0.0, 0.23, -0.3),
)
#: A_o of eq 35 (the transpose of the printed matrix): rows [F_x F_y F_z tau_x tau_y tau_z].
A_OMNI8 = tuple(tuple(row[k] for row in _A_OMNI8_PRINTED) for k in range(6))

#: Eq 9 coefficients a, b, c, d, e (highest power first).
POLY_PAPER = (-0.05252, 1.399, -13.69, 107.2, 979.5)


def actuator_contract(kind: str, A, cmd_rows, w_held=None) -> Contract:
    """The contract of one actuator FMU.

    Parameters
    ----------
    kind : str
        ``"planar6"`` or ``"omni8"`` (the model identifier is ``actuator_<kind>``).
    A : sequence of W rows of N floats
        Default allocation matrix (wrench row k, motor i).
    cmd_rows : tuple of 3 ints
        The 0-based rows of ``A`` that ``u_cmd[1..3] = [F_x, F_y, tau_z]`` commands; the other
        rows are held at zero.
    w_held : tuple of W - 3 floats, optional
        Default weights of the held rows (required when W > 3).

    Examples
    --------
    >>> c = actuator_contract("planar6", A_PLANAR6, (0, 1, 2))
    >>> c.model_identifier, len(c.scalars())
    ('actuator_planar6', 58)
    """
    n_wrench, n_motor = len(A), len(A[0])
    held = [k for k in range(n_wrench) if k not in cmd_rows]
    cmd_units = tuple(WRENCH_UNITS[_ROWS[n_wrench][k]] for k in cmd_rows)
    held_units = tuple(WRENCH_UNITS[_ROWS[n_wrench][k]] for k in held)
    rows = "[F_x F_y tau_z]" if n_wrench == 3 else "[F_x F_y F_z tau_x tau_y tau_z]"
    params = [
        Var(
            "F_max",
            "Real",
            "parameter",
            "Maximum thrust of every motor",
            20.0,
            "N",
            positive=True,
            variability="tunable",
        ),
        Var(
            "A",
            "Real",
            "parameter",
            f"Allocation matrix: wrench {rows} per newton of motor thrust",
            A,
            size=(n_wrench, n_motor),
        ),
        Var(
            "w_fallback",
            "Real",
            "parameter",
            "Weights of the commanded F_x F_y tau_z in the closest-attainable fallback (mode 0); "
            "2.5 1/m = 1/(yaw lever arm) so that yaw is not dropped first",
            (1.0, 1.0, 2.5),
            size=3,
            positive=True,
            variability="tunable",
        ),
    ]
    if held:
        params.append(
            Var(
                "w_held",
                "Real",
                "parameter",
                "Weights of the held-at-zero rows F_z tau_x tau_y in the fallback "
                "(mode 0): large, so that saturation drops commanded wrench rather "
                "than creating a parasitic one",
                w_held,
                size=len(held),
                positive=True,
                variability="tunable",
            )
        )
    params += [
        Var(
            "mode",
            "Integer",
            "parameter",
            "Unattainable command: 0 = closest attainable wrench (weighted), "
            "1 = command scaled down along its own direction",
            0,
            min=0,
            max=1,
            variability="tunable",
        ),
        Var(
            "poly",
            "Real",
            "parameter",
            "Eq 9 motor command coefficients a b c d e: omega = a F^4 + b F^3 + c F^2 + d F + e",
            POLY_PAPER,
            size=5,
        ),
        Var(
            "tau_motor",
            "Real",
            "parameter",
            "Time constant of the first-order motor thrust lag (0: instantaneous)",
            0.0,
            "s",
            min=0.0,
        ),
    ]
    outputs = [
        Var("u", "Real", "output", "Realized wrench [F_x F_y tau_z] = rows of A F_motor", unit=cmd_units, size=3),
    ]
    if held:
        outputs.append(
            Var(
                "u_held",
                "Real",
                "output",
                "Parasitic wrench [F_z tau_x tau_y] = held rows of A F_motor",
                unit=held_units,
                size=len(held),
            )
        )
    outputs += [
        Var("F_motor", "Real", "output", "Actual motor thrust", unit="N", size=n_motor),
        Var(
            "omega_motor",
            "Real",
            "output",
            "Motor command of eq 9 (thrust clamped to [0, F_peak], see omega_clamped)",
            size=n_motor,
        ),
        Var(
            "omega_clamped",
            "Boolean",
            "output",
            "Some motor thrust is above F_peak (eq 9's monotone range): its omega is omega(F_peak)",
        ),
        Var(
            "E_metric",
            "Real",
            "output",
            "Energy metric of eq 34: sum over communication steps of h * sum_i F_i omega_i (end-of-step values)",
        ),
        Var(
            "saturated",
            "Boolean",
            "output",
            "The command was not attainable in the last step (fallback or scaling used)",
        ),
        Var(
            "span_lost", "Boolean", "output", "The working motors no longer positively span the commanded wrench space"
        ),
    ]
    return Contract(
        model_identifier=f"actuator_{kind}",
        model_name=f"slungload.actuator_{kind}",
        description=(
            f"Thrust allocation of the {n_motor}-rotor platform (Das et al., T-ASE "
            "2025, eqs 8-10, 34, 35): exact bounded least-norm allocation, rotor "
            "failures, motor commands of eq 9, first-order motor lag, energy metric"
        ),
        variables=(
            *params,
            Var("u_cmd", "Real", "input", "Commanded wrench [F_x F_y tau_z], platform axes", 0.0, cmd_units, size=3),
            Var("motor_ok", "Boolean", "input", "Motor working (true) or failed (false)", True, size=n_motor),
            *outputs,
            # last, so that the value references of the variables above stay as they were
            Var(
                "warm_start",
                "Boolean",
                "parameter",
                "Warm-start each step's allocation from the previous step's saturated set "
                "(verified, cold start as fallback; same solution up to rounding, several times "
                "cheaper); false: the cold solver every step, bit for bit as before",
                True,
            ),
        ),
        internals=(
            Internal("F_setpoint", size=n_motor, description="thrusts allocated at the start of the last step"),
            Internal("F_peak", description="top of eq 9's monotone range (from poly)"),
            Internal("ok_mask", "unsigned", description="bit i set: motor i+1 was working"),
            Internal("clamp_logged", "int", description="the first clamp was logged"),
            Internal(
                "alloc_state",
                "int",
                size=n_motor,
                description="bound state of the last allocation per motor (-1 at 0, 0 "
                "free, +1 at F_max): the warm start of the next",
            ),
        ),
        constants=(
            ("ACT_N_MOTOR", n_motor),
            ("ACT_N_WRENCH", n_wrench),
            ("ACT_N_HELD", len(held)),
            ("ACT_CMD_ROWS", tuple(cmd_rows)),
        ),
    )


PLANAR6 = actuator_contract("planar6", A_PLANAR6, (0, 1, 2))
OMNI8 = actuator_contract("omni8", A_OMNI8, (0, 1, 5), w_held=(100.0, 250.0, 250.0))
