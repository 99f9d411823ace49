# Section V.E, Fig 13: the estimator in the loop. The controller is fed the estimator's
# q_hat, qd_hat (platform EKF with the cable-length state, eq 26-31, and the load's
# complementary filter, eq 33), sensors with noise; the EKF starts from L1 = 0.75 m while the
# plant's cable is 0.75 m. Scenario 2, composite approach with PD slow.
name: fig13_estimator_L1_075
description: "Fig 13: estimator in the loop, L1 guess 0.75 m (true 0.75 m)"
seed: 7
simulation: {duration: 20.0, step: 0.001}
parameters:
  estimator.L1_guess: 0.75
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
system: {feedback: estimator}
controller: {name: composite, step: 0.001, gains: {preset: sim-pd}}
logging: {rate: 50}
expect:
  - {signal: estimator.L1_hat, stat: abs_max, after: 10.0, lt: 0.76, note: "L1_hat within 1 cm of 0.75 m"}
  - {signal: estimator.L1_hat, stat: min, after: 10.0, gt: 0.74}
paper: {source: "Section V.E, Fig 13"}
