# The built-in default of `slungload run`: scenario 2 of the paper (Table I: platform and load
# perturbed) stabilized by the composite controller (FL slow, the V.B gains), with the planar
# 6-rotor actuator (20 N motors) in the loop and the true state as feedback, 20 s at 1 kHz.
name: default
description: "Scenario 2 of the paper, composite controller, planar 6-rotor actuator"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
logging: {rate: 50}
expect:
  - {kpi: stable, eq: true, note: "the whole system comes to rest"}
