# Two-way coupling with a vendor crane: our platform hangs from the tip of the crane stand-in FMU
# (project:crane_boom, a slewing boom whose tip is compliant, exported as a bond-graph tool would:
# force in p.e, velocity out p.f) through a power bond. The plant takes the tip's velocity
# (suspension_input 1) and returns the force its cable puts on the tip (F_suspension); the crane
# feels the hanging mass (static deflection m_total g / k_tip = 5.9 mm) and the swing.
# The boom slews at 0.01 rad/s from 0.5 s (0.2 m/s at the 20 m tip); the composite controller
# stabilizes the platform and load from scenario 2's start. Choices the paper does not give:
# the crane's k_tip 1e4 N/m, c_tip 50 N.s/m, m_tip 25 kg (3.2 Hz, damping ratio 0.05).
name: crane_two_way
description: Platform and load hanging from a vendor crane's compliant tip through a power bond; the boom slews.
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
parameters:
  plant.suspension_input: 1
system:
  blocks:
    crane: {fmu: project:crane_boom, step: 0.001}
  connections:
    - {from: crane.p.f, to: plant.v_suspension}
    - {from: plant.F_suspension, to: crane.p.e}
bonds:
  tip:
    a: {effort: plant.F_suspension, flow: plant.v_suspension}
    b: {effort: crane.p.e, flow: crane.p.f}
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
events:
  - at: 0.5
    set: {crane.slew_rate: 0.01}
logging: {rate: 100}
# plots.png: the sway panels (our plant), then these
plots:
  "the crane's tip deflection (static sag 5.9 mm)": [crane.tip_deflection]
  "the bond's force on the crane tip, plant.F_suspension (-m_total g = -59.2 N at rest)": [plant.F_suspension]
  "motor forces": [actuator.F_motor]
expect:
  - {kpi: stable, eq: true, note: "ours: the controller stabilizes platform and load on the moving, compliant tip (measured: decay 0.34 1/s, settled by 13.1 s)"}
  - {signal: 'crane.tip_deflection[3]', stat: mean, after: 15.0, lt: -0.0059, note: "ours: the tip sags m_total g / k_tip = 59.154 N / 1e4 N/m = 5.915 mm under the hanging system (measured -5.9154 mm)"}
  - {signal: 'crane.tip_deflection[3]', stat: mean, after: 15.0, gt: -0.0060, note: "ours: as above, from above"}
  - {signal: 'crane.tip_deflection[3]', stat: min, lt: -0.0100, note: "ours: released undeflected, the lightly damped tip (zeta 0.05) overshoots to about 1.8 x the static sag (measured -10.59 mm)"}
  - {kpi: bonds.tip.residual_relative, lt: 0.005, note: "ours: the explicit coupling's energy residual at 1 ms is small against the energy exchanged (measured -0.0062 J of 5.21 J, -0.12 %)"}
  - {kpi: bonds.tip.residual_relative, gt: -0.005, note: "ours: as above, from below"}
