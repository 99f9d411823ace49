# Section VI.A: the indoor experiment set-up: motors limited to 9 N (half their capacity),
# the experiment's gains, composite approach with PD slow; load 1.85 kg (1.4 kg known + 0.45 kg unknown).
# Not reproduced: stable in the paper's experiment (Fig 20b).  In our model the VI.A gains are
# unstable at rest with the 1.85 kg load too (max Re +2.08 1/s at 10.6 rad/s, CA PD, nominal
# 1.4 kg); the 9 N motors saturate almost all the time and hold the swing to a bounded,
# unsettled oscillation (the load near 0.2 rad after 25 s).  See indoor_known_load.
name: indoor_unknown_load
description: "Indoor experiment: 9 N motors, experiment gains, load 1.85 kg (1.4 kg known + 0.45 kg unknown)"
simulation: {duration: 30.0, step: 0.001}
parameters:
  plant.m_load: 1.85
  actuator.F_max: 9.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.002, gains: {preset: indoor}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: marginal, note: "ours, against the paper's Fig 20b: the VI.A gains, unstable at rest in our model, end in a sustained swing under saturation (no decay in the second half)"}
  - {kpi: saturated_fraction, ge: 0.9, note: "ours: the 9 N motors saturate most of the time"}
  - {signal: 'plant.q[7]', stat: abs_max, after: 25.0, gt: 0.1, note: "ours: not settled after 25 s"}
paper:
  figure: Fig 20
  source: "Section VI.A, Fig 20b"
  claim: "stable in the experiment"
  show:
    re: {linear: max_real, format: "+.2f"}
    omega: {linear: frequency, format: ".1f"}
    saturated: {kpi: saturated_fraction, format: ".0%"}
    q6: {signal: "plant.q[6]", format: ".2f"}
  finding: "unstable at rest, Re {re} 1/s (at {omega} rad/s), mostly the load's swing q6 with q1; the 9 N motors saturate {saturated} of the time and |q6| reaches {q6} rad. The experiment's gains do not fit our model (whose parameters the paper says are the indoor system's); unexplained."
