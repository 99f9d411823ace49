# Sections V.F-G, Figs 16-18: 50 kg load, 20 N motors, V.B gains: the actuators saturate.
# Not reproduced: the paper reports a saturated but stable response ("a marginal increase in
# the response time").  In our model the loop (V.B FL gains, CA, nominal 1.4 kg) is stable at
# rest only at full gain: its least damped mode, at 78 rad/s (the platform's swing, q4/q5, against
# the 50 kg load), has Re -0.21 1/s, and with the wrench scaled by 0.5 it is unstable (+0.21).
# Saturating motors act as such a reduced gain: after the saturated start the platform swing
# grows into a limit cycle (q5 from 0.007 rad in the first 5 s to about 0.15 rad) with the
# motors saturated almost all the time.  The same set with 60 N motors (fig17_50kg_60N) is
# stable.  The expectations state what we measure.
name: fig16_50kg_20N
description: "50 kg load, 20 N motors, V.B gains: the actuators saturate"
simulation: {duration: 20.0, step: 0.001}
parameters:
  plant.m_load: 50.0
  actuator.F_max: 20.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: unstable, note: "ours, against the paper's Fig 16: the oscillation still grows in the second half under saturation"}
  - {kpi: saturated_fraction, ge: 0.8, note: "paper and ours: the 20 N motors saturate"}
  - {signal: 'plant.q[5]', stat: abs_max, after: 10.0, gt: 0.1, note: "ours: the platform swing grew from 0.007 rad"}
  - {signal: 'plant.q', stat: abs_max, after: 5.0, lt: 0.2, note: "ours: bounded by saturation, not a divergence"}
paper:
  figure: Fig 16
  source: "Section V.F-G, Fig 16"
  claim: "saturates, marginally slower"
  show:
    stability: {kpi: stability}
    rate: {kpi: stability_fit.rate_1_s, format: "+.3f"}
    saturated: {kpi: saturated_fraction, format: ".0%"}
    omega: {linear: frequency, format: ".0f"}
    re: {linear: max_real, format: "+.2f"}
    gain: {linear: min_stable_gain}
    q5_early: {signal: "plant.q[5]", after: 0, before: 5, format: ".3f"}
    q5_late: {signal: "plant.q[5]", after: 10, format: ".3f"}
  finding: "{stability} (envelope rate {rate} 1/s), saturated {saturated} of the time. At rest the loop's least damped mode ({omega} rad/s, the platform swing against the load) has Re {re} 1/s, and the loop stays stable only down to a factor {gain} on the wrench; saturation is such a gain reduction, and the platform swing q5 grows from {q5_early} rad (first 5 s) to {q5_late} rad (after 10 s), a limit cycle. With 60 N motors (fig17_50kg_60N) the same set is stable."
