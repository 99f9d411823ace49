# Section VI.A: the indoor experiment set-up: motors limited to 9 N (half their capacity),
# the experiment's gains, composite approach with PD slow; load 1.4 kg.
# Not reproduced: the paper's experiment (Fig 20) is stable with these gains.  In our model
# (whose parameters the paper says are the indoor system's) the loop at rest is unstable, as
# printed: a real mode at +5.27 1/s (CA; +9.16 SA), mostly the load's swing q6 with q1: the
# medium-fast term cancels the load's gravity through the nominal model and K_pm = 5,
# K_dm = 0.0045 leave it almost without stiffness and damping, while the other terms (K_pf =
# 0.1, K_ps = 17.31 N m/rad) are far too weak to hold what that cancellation pushes onto the
# slow and fast joints.  Scaling the medium or fast gains alone up to 100x does not stabilize
# it.  In the run the load goes over the top within 5 s with the 9 N motors saturated; the run
# is cut at 10 s (continuing, the EKF, which is not in the loop, fails at 21 s when the state
# leaves its model's range).  What does work on this set-up: indoor_known_load_sim_pd.
name: indoor_known_load
description: "Indoor experiment: 9 N motors, experiment gains, load 1.4 kg"
simulation: {duration: 10.0, step: 0.001}
parameters:
  plant.m_load: 1.4
  actuator.F_max: 9.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.002, gains: {preset: indoor}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: diverged, note: "ours, against the paper's Fig 20a: the VI.A gains are unstable in our model (+5.27 1/s at rest); the load cable q6 passes pi at 3.7 s"}
  - {signal: 'plant.q[6]', stat: abs_max, gt: 3.2, note: "ours: the load goes over the top"}
  - {kpi: saturated_fraction, ge: 0.9, note: "ours: the 9 N motors saturate most of the time"}
paper:
  figure: Fig 20
  source: "Section VI.A, Fig 20a"
  claim: "stable in the experiment"
  show:
    re: {linear: max_real, format: "+.2f"}
    omega: {linear: frequency, format: ".1f"}
    saturated: {kpi: saturated_fraction, format: ".0%"}
    q6: {signal: "plant.q[6]", format: ".2f"}
  finding: "unstable at rest, Re {re} 1/s (at {omega} rad/s), mostly the load's swing q6 with q1; the 9 N motors saturate {saturated} of the time and |q6| reaches {q6} rad. The experiment's gains do not fit our model (whose parameters the paper says are the indoor system's); unexplained."
