# Table III S2: omnidirectional 8-rotor platform, composite approach, scenario 2
# The omnidirectional 8-rotor platform (A_o of eq 35) realizing the same 3-D wrench with
# F_z, tau_x, tau_y held at zero; composite approach with the V.B gains (fair comparison).
name: table3_s2_omni
description: "Table III S2: omnidirectional 8-rotor platform, composite approach, scenario 2"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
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
  source: "Table III, S2 (CA)"
  row: "S2 (CA)"
  case: S2
  claim: "the omnidirectional platform consumes 151.8 % more energy than the planar one in S2"
  kpis: {response_time_s: {q6: 8.83, q7: 11.38}, peak_rad: {q6: 0.109, q7: 0.082}, energy_metric: 79470}
  values: {energy_vs_planar: 1.518}
  show:
    energy_vs_planar: {kpi: energy_metric, relative_to: table2_s2_ca, format: "+.1%"}
  finding: "{energy_vs_planar} against the planar platform (table2_s2_ca); the difference is not explained by our runs."
