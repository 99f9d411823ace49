# Sections V.F-G, Figs 16-18: 100 kg load, 120 N motors, V.B gains.
# Not reproduced: the paper reports a response like the nominal one.  In our model the loop
# (V.B FL gains, CA, nominal 1.4 kg) with a 100 kg load is linearly unstable at rest: a pair of
# modes at 107 rad/s (the platform's swing against the load) with Re +0.17 1/s, continuous and
# sampled at 1 kHz alike.  The motors are not the cause: from 5 s to 10 s the actuators are not
# saturated at all while the oscillation grows from the residue of the transient; by 15 s the
# motors saturate and the yaw q3 spins.  (The paper's Fig 15 already notes the eigenvalues
# move to the imaginary axis as the load grows.)  The V.G tuned set with yaw D 65.1 stabilizes
# the same plant: fig18_100kg_tuned_kds65.
name: fig17_100kg_120N
description: "100 kg load, 120 N motors, V.B gains"
simulation: {duration: 20.0, step: 0.001}
parameters:
  plant.m_load: 100.0
  actuator.F_max: 120.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: diverged, note: "ours, against the paper's Fig 17: linearly unstable at rest in our model (107 rad/s mode); the yaw spins past pi at 15.3 s"}
  - {signal: 'actuator.saturated', stat: max, after: 5.0, before: 10.0, lt: 0.5, note: "ours: unsaturated while the oscillation grows (not a saturation effect)"}
  - {signal: 'plant.q', stat: abs_max, after: 5.0, before: 10.0, lt: 0.05, note: "ours: still small then"}
  - {signal: 'plant.q[3]', stat: abs_max, gt: 1.0, note: "ours: the yaw spins once the motors saturate"}
paper:
  figure: Fig 17
  source: "Section V.F-G, Fig 17"
  claim: "like the nominal response"
  show:
    re: {linear: max_real, format: "+.2f"}
    omega: {linear: frequency, format: ".0f"}
    z: {linear: max_z, format: ".4f"}
    saturated: {signal: actuator.saturated, stat: share_true, after: 5, before: 10, format: ".0%"}
    q3: {signal: "plant.q[3]", format: ".0f"}
  finding: "linearly unstable at rest, Re {re} 1/s at {omega} rad/s (sampled at 1 kHz: |z| = {z}); the motors are saturated {saturated} of 5-10 s while the oscillation grows, and then the yaw spins (|q3| up to {q3} rad). Not a saturation effect."
