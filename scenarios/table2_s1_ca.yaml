# [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.15]
# Table I initial state, the paper's V.B gains, planar 6-rotor actuator with 20 N motors.
name: table2_s1_ca
description: [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.15]
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: composite
controller: {name: sim-fl, step: 0.001, gains: {preset: Table II, S1 (CA)}}
logging: {rate: 50}
expect:
  - {kpi: stable, eq: true}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "the load has settled"}
  - {signal: 'plant.q[7]', stat: abs_max, after: 15.0, lt: 0.005}
paper:
  source: "7.44"
  kpis: {response_time_s: {q6: 9.69, q7: 0.047}, peak_rad: {q6: 0.043, q7: 21870}, energy_metric: }
