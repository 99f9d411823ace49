# Table II S1 (CA): composite approach, FL slow, scenario 1.
# Table I initial state, the paper's V.B gains, planar 6-rotor actuator with 20 N motors.
name: table2_s1_ca
description: "Table II S1 (CA): composite approach, FL slow, scenario 1"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.D): the controller stabilizes scenario 1; ours: the error's envelope decays"}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "paper: the load settles (Table II: under 15 s) (5 mrad)"}
  - {signal: 'plant.q[7]', stat: abs_max, after: 15.0, lt: 0.005, note: "paper: as q6"}
paper:
  figure: Table II
  source: "Table II, S1 (CA)"
  row: "S1 (CA)"
  case: S1
  kpis: {response_time_s: {q6: 7.44, q7: 9.69}, peak_rad: {q6: 0.047, q7: 0.043}, energy_metric: 21870}
