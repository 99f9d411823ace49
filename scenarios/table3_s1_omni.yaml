# Table III S1: omnidirectional 8-rotor platform, composite approach, scenario 1
# The omnidirectional 8-rotor platform (A_o of eq 35) realizing the same 3-D wrench with
# F_z, tau_x, tau_y held at zero; composite approach with the V.B gains (fair comparison).
name: table3_s1_omni
description: "Table III S1: omnidirectional 8-rotor platform, composite approach, scenario 1"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.15]
system:
  blocks:
    actuator: {fmu: "project:actuator_omni8"}
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (Table III): the omnidirectional platform stabilizes the load too"}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "paper: the load settles (5 mrad)"}
paper:
  figure: Table III
  source: "Table III, S1 (CA)"
  row: "S1 (CA)"
  case: S1
  claim: "the omnidirectional platform consumes 17.19 % more energy than the planar one in S1"
  kpis: {response_time_s: {q6: 7.45, q7: 9.66}, peak_rad: {q6: 0.045, q7: 0.041}, energy_metric: 35630}
  values: {energy_vs_planar: 0.1719}
  show:
    energy_vs_planar: {kpi: energy_metric, relative_to: table2_s1_ca, format: "+.1%"}
  finding: "{energy_vs_planar} against the planar platform (table2_s1_ca); the difference is not explained by our runs."
