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
  source: "Table III, S1 (CA)"
  kpis: {response_time_s: {q6: 7.45, q7: 9.66}, peak_rad: {q6: 0.045, q7: 0.041}, energy_metric: 35630}
  note: "the paper reports the omnidirectional platform consuming 17.19 % (S1) and 151.8 % (S2) more than the planar one"
