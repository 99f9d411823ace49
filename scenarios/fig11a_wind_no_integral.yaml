# Section V.E, Fig 11a: wind on the platform and on a 5 kg load, ramping from 5 s over 2.5 s
# to 5 N (we apply it along x and y on each body; the paper does not say how the 5 N splits),
# controller's nominal load 1.4 kg; composite with PD slow.
name: fig11a_wind_no_integral
description: "Fig 11a: wind ramp on platform and 5 kg load"
simulation: {duration: 30.0, step: 0.001}
parameters:
  plant.m_load: 5.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-pd}}
disturbances:
  - {body: platform, profile: ramp, value: [5.0, 5.0, 0.0], start: 5.0, duration: 2.5}
  - {body: load, profile: ramp, value: [5.0, 5.0, 0.0], start: 5.0, duration: 2.5}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.E, Fig 11a): stable under the wind without integral action"}
  - {signal: 'plant.q[1]', stat: abs_final, gt: 0.005, note: "paper: a steady-state error without integral action (over 5 mrad)"}
paper:
  figure: Fig 11
  source: "Section V.E, Fig 11a"
