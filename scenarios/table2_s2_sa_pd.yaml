# [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
# Table I initial state, the paper's V.B gains, planar 6-rotor actuator with 20 N motors.
name: table2_s2_sa_pd
description: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: superposition
controller: {name: sim-pd, step: 0.001, gains: {preset: Table II, S2 (SA, PD)}}
logging: {rate: 50}
expect:
  - {kpi: stable, eq: true}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "the load has settled"}
  - {signal: 'plant.q[7]', stat: abs_max, after: 15.0, lt: 0.005}
paper:
  source: "11.40"
  kpis: {response_time_s: {q6: 12.93, q7: 0.069}, peak_rad: {q6: 0.076, q7: 29470}, energy_metric: }
