# [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.15]
# Table I initial state, the paper's V.B gains, planar 6-rotor actuator with 20 N motors.
name: table2_s1_sa
description: [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.15]
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: superposition
controller: {name: sim-fl, step: 0.001, gains: {preset: Table II, S1 (SA)}}
logging: {rate: 50}
expect:
  - {kpi: stable, eq: true}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "the load has settled"}
  - {signal: 'plant.q[7]', stat: abs_max, after: 15.0, lt: 0.005}
paper:
  source: "7.49"
  kpis: {response_time_s: {q6: 9.69, q7: 0.045}, peak_rad: {q6: 0.043, q7: 20640}, energy_metric: }
