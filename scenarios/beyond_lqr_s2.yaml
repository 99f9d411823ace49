# Beyond the paper: LQR on the 14-state linearization with the 3-D wrench, designed for a
# prescribed degree of stability with the wrench of Table I's initial states kept inside the
# 20 N motors' polytope. Goal: scenario 2 settles in <= 5 s, motors <= 20 N, less energy than CA.
name: beyond_lqr_s2
description: LQR (beyond the paper) on scenario 2
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: lqr, step: 0.001, gains: {preset: lqr}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "ours: the LQR stabilizes scenario 2"}
  - {kpi: response_time_s.q6, le: 5.0, note: "ours: settles within 5 s (CA: 13 s)"}
  - {kpi: response_time_s.q7, le: 5.0, note: "ours: as q6"}
  - {kpi: saturated_fraction, eq: 0.0, note: "ours: the LQR never asks more than the 20 N motors give"}
  - {kpi: energy_metric, lt: 31560, note: "ours: less than the paper's CA on scenario 2 (Table II: 31560)"}
  - {kpi: energy_metric, compare: table2_s2_ca.yaml, lt: 1.0, note: "ours: less than our CA on scenario 2"}
paper:
  figure: Table II
  source: "beyond the paper: Table II's scenario 2 with an LQR (ours)"
  row: beyond_lqr_s2
  case: S2
  show:
    t6: {kpi: response_time_s.q6}
    t6_ca: {kpi: response_time_s.q6, study: table2_s2_ca}
    force: {kpi: max_motor_force_N, format: ".1f"}
    energy: {kpi: energy_metric, format: ".0f"}
    energy_ca: {kpi: energy_metric, study: table2_s2_ca, format: ".0f"}
  finding: "The LQR on the 14-state linearization settles scenario 2 in {t6} s (q6) against {t6_ca} s for CA, with motors at most {force} N and an energy metric of {energy} against {energy_ca}."
