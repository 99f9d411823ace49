# Table II S2 (CA, PD): composite approach, PD slow, scenario 2.
# Table I initial state, the paper's V.B gains, planar 6-rotor actuator with 20 N motors.
name: table2_s2_ca_pd
description: "Table II S2 (CA, PD): composite approach, PD slow, scenario 2"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-pd}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.D): the controller stabilizes scenario 2; ours: the error's envelope decays"}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "paper: the load settles (Table II: under 15 s) (5 mrad)"}
  - {signal: 'plant.q[7]', stat: abs_max, after: 15.0, lt: 0.005, note: "paper: as q6"}
paper:
  figure: Table II
  source: "Table II, S2 (CA, PD)"
  row: "S2 (CA, PD)"
  case: S2
  kpis: {response_time_s: {q6: 11.43, q7: 12.98}, peak_rad: {q6: 0.069, q7: 0.076}, energy_metric: 29060}
