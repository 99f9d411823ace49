# Section V.E, Fig 13: the estimator in the loop. The controller is fed the estimator's q_hat,
# qd_hat: the EKF whose state includes the load (load_estimator: 1, the paper's future work;
# eqs 26-31 with the load's joints and the load IMU as a measurement), sensors with noise, the
# estimate starting at rest while the plant starts 0.2 rad away; the EKF starts from
# L1 = 0.85 m while the plant's cable is 0.75 m. Scenario 2, composite approach with PD slow.
# The paper's own load estimate, eq 33's complementary filter, cannot feed the controller: an
# ideal pendulum's accelerometer reads the specific force along its cable, so the filter sees
# almost none of the swing and the loop goes unstable (fig13_estimator_eq33.yaml shows it).
# L1_hat is learned while the system moves: the controller stops the swing in a few seconds,
# which leaves it about 5 mm of standard deviation (over estimator seeds 1-4, 10 of 12 runs of
# the three guesses end within 1 cm); the wrench follows the estimate's noise, so the energy
# metric is about 2.4 times the true-state loop's (table2_s2_ca_pd).
name: fig13_estimator_L1_085
description: "Fig 13: estimator (full EKF) in the loop, L1 guess 0.85 m (true 0.75 m)"
simulation: {duration: 20.0, step: 0.001}
parameters:
  estimator.L1_guess: 0.85
  estimator.load_estimator: 1
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
system: {feedback: estimator}
controller: {name: composite, step: 0.001, gains: {preset: sim-pd}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.E, Fig 13): stable with the estimate in the loop (ours: the full EKF)"}
  - {signal: estimator.L1_hat, stat: max, after: 10.0, lt: 0.76, note: "paper: the cable length estimate converges (within 1 cm of 0.75 m after 10 s)"}
  - {signal: estimator.L1_hat, stat: min, after: 10.0, gt: 0.74, note: "paper: as above, from below"}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "paper: the load settles (5 mrad)"}
  - {signal: 'plant.q[7]', stat: abs_max, after: 15.0, lt: 0.005, note: "paper: as q6"}
paper:
  figure: Fig 13
  source: "Section V.E, Fig 13"
