# Sections V.F-G, Figs 16-18: 50 kg load, 60 N motors, the V.G tuned gains (superposition).
# Not reproduced as printed: the V.G set has the yaw derivative gain 651 N m s/rad (every other
# gain is the sim-pd one times about 3.3; this one is 32.6 x 20).  On the platform's yaw inertia
# (I_zz = 0.0682 kg m2) it puts a closed-loop pole at -651 / 0.0682 = -9545 rad/s: the continuous
# loop is stable (Re -0.27 1/s), but at the paper's 1 kHz the sampled loop has z = -8.5 (a
# 500 Hz alternation of tau_z; stable only for a step below 2 I_zz / 651 = 0.21 ms).  In the run
# the yaw q3 spins and the motors are saturated all the time.  With the yaw D gain 65.1 the
# same set stabilizes 50 and 100 kg: fig18_50kg_tuned_kds65, fig18_100kg_tuned_kds65.
name: fig18_50kg_tuned
description: "50 kg load, 60 N motors, the V.G tuned gains (superposition)"
simulation: {duration: 20.0, step: 0.001}
parameters:
  plant.m_load: 50.0
  actuator.F_max: 60.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: superposition, step: 0.001, gains: {preset: tuned-50kg}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: diverged, note: "ours, against the paper's Fig 18: the yaw D gain 651 is unstable at a 1 kHz controller (the yaw spins past pi at 2.1 s)"}
  - {kpi: saturated_fraction, ge: 0.99, note: "ours: saturated almost throughout"}
  - {signal: 'plant.q[3]', stat: abs_max, gt: 10.0, note: "ours: the yaw spins"}
paper:
  figure: Fig 18
  source: "Section V.F-G, Fig 18"
  show:
    fastest: {linear: fastest, format: ".0f"}
    re: {linear: max_real, format: "+.2f"}
    z: {linear: max_z, format: ".2f"}
    q3: {signal: "plant.q[3]", format: ".0f"}
    saturated: {kpi: saturated_fraction, format: ".1%"}
  finding: "The printed yaw D gain 651 puts a pole at -{fastest} rad/s (651 over the platform's yaw inertia): the continuous loop is stable (Re {re} 1/s) but at the 1 kHz controller rate the sampled loop has |z| = {z}; the yaw spins (|q3| up to {q3} rad), saturated {saturated}. Read as 65.1 (the pattern of the other gains; ours): fig18_50kg_tuned_kds65 and fig18_100kg_tuned_kds65."
