# Section V.E, Fig 11b: wind on the platform and on a 5 kg load, ramping from 5 s over 2.5 s
# to 5 N (we apply it along x and y on each body; the paper does not say how the 5 N splits),
# controller's nominal load 1.4 kg; composite with PD slow, with integral action (eq 36).
name: fig11b_wind_integral
description: "Fig 11b: wind ramp on platform and 5 kg load, with integral action (eq 36)"
simulation: {duration: 30.0, step: 0.001}
parameters:
  plant.m_load: 5.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-pd-integral}}
disturbances:
  - {body: platform, profile: ramp, value: [5.0, 5.0, 0.0], start: 5.0, duration: 2.5}
  - {body: load, profile: ramp, value: [5.0, 5.0, 0.0], start: 5.0, duration: 2.5}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.E, Fig 11b): stable under the wind with integral action"}
  - {signal: 'plant.q[1]', stat: abs_final, compare: fig11a_wind_no_integral.yaml, lt: 0.05, note: "paper: integral action removes the slow joints' steady-state error of Fig 11a (to under 5 % of it)"}
  - {signal: 'plant.q[2]', stat: abs_final, compare: fig11a_wind_no_integral.yaml, lt: 0.05, note: "paper: as q1"}
paper:
  figure: Fig 11
  source: "Section V.E, Fig 11b"
