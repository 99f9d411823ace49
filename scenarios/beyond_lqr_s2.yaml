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
  - {kpi: stable, eq: true}
  - {kpi: response_time_s.q6, le: 5.0, note: "settles within 5 s"}
  - {kpi: response_time_s.q7, le: 5.0}
  - {kpi: max_motor_force_N, le: 20.0}
  - {kpi: saturated_fraction, eq: 0.0, note: "never saturates"}
  - {kpi: energy_metric, lt: 31560, note: "less than the paper's CA on scenario 2"}
