"""The crane stand-in FMU's contract: a slewing boom whose compliant tip is a power port ``p``.

It stands in for a crane vendor's export from a bond-graph tool (20-sim, a Modelica tool with
OSP-IS ports): the tip is a mechanical port named as those tools name one, the effort ``p.e[1..3]``
(the force on the tip, N, world axes: an input) and the flow ``p.f[1..3]`` (the tip's velocity,
m/s, world axes: an output), declared as the OSP ``LinearMechanicalPort`` ``tip``.  Wired to our
plant, ``p.e`` takes the plant's ``F_suspension`` and ``p.f`` feeds its ``v_suspension``.

The physics (``crane.c``): the rigid boom's tip point ``b(t)`` turns about the slewing axis (world
z, through the tower) at radius ``R_boom``, by the angle ``psi`` integrated from the input
``slew_rate``; the compliant tip is a point mass ``m_tip`` on an isotropic spring ``k_tip`` and
damper ``c_tip`` to ``b(t)``::

    m_tip x'' = -k_tip (x - b(t)) - c_tip (x' - b'(t)) + p.e

``x`` is the tip's position relative to where it is at t = 0, the origin of the plant's world frame
(the suspension point).  Gravity on the tip's own mass is carried by the boom (it is in the rigid
geometry); ``F_static`` is the force the tip carries at the start: the boom's tip point starts at
``-F_static / k_tip``, so that the tip starts at the origin *in equilibrium* under that force (set it
to the hanging weight, ``(0, 0, -m g)``, to start at rest with the load on; the default 0 starts
undeflected, and a load hung on then sinks by ``m g / k_tip`` and rings).  The tip starts at rest
relative to the boom (``x'(0) = b'(0)``).

Defaults: ``k_tip = 1e4 N/m`` (a 10 kg load deflects the tip by 9.8 mm, our 6.03 kg platform and
load by 5.9 mm), ``m_tip = 25 kg`` (``sqrt(k/m) = 20 rad/s``, 3.18 Hz: the first bending mode of a
boom tip), ``c_tip = 50 N s/m`` (damping ratio ``c / (2 sqrt(k m)) = 0.05``, lightly damped steel),
``R_boom = 20 m``.
"""

from __future__ import annotations

from fmus.contract import Contract, Internal, OspGroup, Var

__all__ = ["CONTRACT", "N_STATE"]

#: The integrated state: tip position x[3], velocity v[3], slew angle, damper and drive work.
N_STATE = 9

CONTRACT = Contract(
    model_identifier="crane_boom",
    model_name="slungload.crane_boom",
    description=(
        "Vendor crane stand-in: a slewing boom whose compliant tip (mass, isotropic spring and damper) "
        "is a bond-graph power port p (force p.e in, velocity p.f out, world axes), RK4 integration"
    ),
    variables=(
        # parameters
        Var(
            "R_boom",
            "Real",
            "parameter",
            "Radius of the boom tip's circle about the slewing axis (world z through the tower)",
            20.0,
            "m",
            positive=True,
        ),
        Var(
            "slew_angle_start",
            "Real",
            "parameter",
            "Slew angle at t = 0: the boom points from the tower along (cos, sin, 0) of it",
            0.0,
            "rad",
        ),
        Var(
            "m_tip", "Real", "parameter", "Mass of the compliant tip", 25.0, "kg", positive=True, variability="tunable"
        ),
        Var(
            "k_tip",
            "Real",
            "parameter",
            "Stiffness of the tip against the rigid boom (isotropic)",
            1.0e4,
            "N/m",
            positive=True,
            variability="tunable",
        ),
        Var(
            "c_tip",
            "Real",
            "parameter",
            "Damping of the tip against the rigid boom (isotropic)",
            50.0,
            "N.s/m",
            min=0.0,
            variability="tunable",
        ),
        Var(
            "F_static",
            "Real",
            "parameter",
            "Force on the tip at t = 0, world axes: the tip starts at the origin in equilibrium under it",
            0.0,
            "N",
            size=3,
        ),
        Var("n_substeps", "Integer", "parameter", "RK4 substeps per communication step", 1, min=1, max=100000),
        # inputs
        Var("p.e", "Real", "input", "Port effort: the force on the tip, world axes", 0.0, "N", size=3),
        Var("slew_rate", "Real", "input", "Slew rate of the boom about world z", 0.0, "rad/s"),
        # outputs
        Var("p.f", "Real", "output", "Port flow: the tip's velocity, world axes", unit="m/s", size=3),
        Var("slew_angle", "Real", "output", "Slew angle of the boom", unit="rad"),
        Var(
            "tip_position",
            "Real",
            "output",
            "Tip position relative to its position at t = 0, world axes",
            unit="m",
            size=3,
        ),
        Var(
            "tip_deflection",
            "Real",
            "output",
            "Tip position minus the rigid boom's tip point, world axes",
            unit="m",
            size=3,
        ),
        Var(
            "E_tip",
            "Real",
            "output",
            "Energy of the tip: kinetic (inertial frame) plus spring",
            unit="J",
        ),
        Var("W_damper", "Real", "output", "Energy the tip's damper dissipated since t = 0", unit="J"),
        Var(
            "W_drive",
            "Real",
            "output",
            "Work the slewing boom did on the tip since t = 0 (E_tip - E_tip(0) = work of p.e - W_damper + W_drive)",
            unit="J",
        ),
    ),
    internals=(
        Internal("x", size=N_STATE, description="integration state [x, v, psi, W_damper, W_drive]"),
        Internal(
            "centre", size=3, description="the slewing axis's point at the tip's height: b = centre + R (cos, sin, 0)"
        ),
    ),
    osp=(OspGroup("tip", effort="p.e", flow="p.f"),),
    step_size=1e-3,
    stop_time=10.0,
)
