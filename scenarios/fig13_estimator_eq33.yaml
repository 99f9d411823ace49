# Section V.E with the paper's own load estimate: the platform EKF (eqs 26-31, cable length as
# a state) and the complementary filter of eq 33 for the load (load_estimator: 0) feed the
# composite controller; L1 guess = the true 0.75 m, so nothing here is about the cable length.
# What happens: the loop is UNSTABLE. The load's accelerometer hangs on a cable, so it reads
# the specific force along the cable whatever the swing; eq 33's accelerometer tilt stays near
# zero and, with alpha = 0.4 per 1 kHz sample, the gyro's memory is 2 ms. Between 2 and 5 s
# q_hat[6] stays within 0.04 rad while the load swings by 0.4 rad; the controller, which
# damps the load through q6, q7, pumps the swing instead, to 1.4 rad by 10-15 s and 1.7 rad by
# 20 s, with the motors saturated half of the time. The same estimator open loop: q6, q7 errors
# of 0.19 rad RMS (README, estimator). The Fig 13 scenarios therefore use the full EKF.
name: fig13_estimator_eq33
description: "Fig 13 with eq 33 for the load (platform EKF + complementary filter): the loop goes unstable"
simulation: {duration: 20.0, step: 0.001}
parameters:
  estimator.L1_guess: 0.75
  estimator.load_estimator: 0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
system: {feedback: estimator}
controller: {name: composite, step: 0.001, gains: {preset: sim-pd}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: marginal, note: "ours: with the platform EKF + eq 33 in the loop the load swing, once pumped up, is sustained (no decay in the second half: a limit cycle, not the paper's settling)"}
  - {signal: 'plant.q[6]', stat: abs_max, after: 2.0, before: 5.0, gt: 0.3, note: "ours: the load swings..."}
  - {signal: 'estimator.q_hat[6]', stat: abs_max, after: 2.0, before: 5.0, lt: 0.1, note: "ours: ...and eq 33 hardly sees it"}
  - {signal: 'plant.q[6]', stat: abs_max, after: 10.0, gt: 1.0, note: "ours: the swing grows past 1 rad"}
paper:
  figure: Fig 13
  source: "Section V.E, Fig 13; Section IV, eq 33"
