# [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
# Table I initial state, the paper's V.B gains, planar 6-rotor actuator with 20 N motors.
name: table2_s2_sa
description: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: superposition
controller: {name: sim-fl, step: 0.001, gains: {preset: Table II, S2 (SA)}}
logging: {rate: 50}
expect:
  - {kpi: stable, eq: true}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "the load has settled"}
  - {signal: 'plant.q[7]', stat: abs_max, after: 15.0, lt: 0.005}
paper:
  source: "8.84"
  kpis: {response_time_s: {q6: 11.40, q7: 0.099}, peak_rad: {q6: 0.092, q7: 29610}, energy_metric: }
