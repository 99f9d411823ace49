# Section VI.B, Figs 21-23: the overhead crane set-up: L1 = 3.7 m, L2 = 0.45 m, 22 kg load,
# motors limited to 75 % of 20 N. Choices the paper does not give (varied in the
# crane_sensitivity_* scenarios): hook mass 5.0 kg, L3 = 1.0 m, and the operator's motion: the
# trolley shuttles 2 m along x and back at up to 0.5 m/s, 0.5 m/s2, dwelling 2 s, 3 cycles.
# Overhead crane, OSC, sensitivity: hook mass 5 kg
# Not reproduced: the paper's load stays bounded under control and swings more without it.  In
# our model the VI.B gains are linearly unstable at rest (max Re +1.65 1/s at 8.2 rad/s for this hook
# mass, L3 = 1 m): K_pl = 2, K_dl = 0.002 after the load term cancels the load's gravity leave the
# load almost free, and the coupling through the platform drives it.  The oscillation grows until
# the 15 N motors saturate and then stays bounded, larger than the crane motion alone causes
# (crane_uncontrolled).  The loop is stable with the whole wrench scaled by 0.5, or with stiffer
# load gains K_pl = 200, K_dl = 20 (ours: crane_osc_stiff_load).  The EKF is removed: it is not in
# the loop (true-state feedback) and fails when the state leaves its model's range.
name: crane_sensitivity_hook_5kg
description: "Overhead crane, OSC, sensitivity: hook mass 5 kg"
simulation: {duration: 30.0, step: 0.001}
parameters:
  plant.L1: 3.7
  plant.L2: 0.45
  plant.L3: 1.0
  plant.m_hook: 5.0
  plant.m_load: 22.0
  actuator.F_max: 15.0
system:
  remove: [estimator]
  blocks:
    trolley:
      python: shuttle
      step: 0.001
      options: {distance: 2.0, v_max: 0.5, a_max: 0.5, dwell: 2.0, cycles: 3, start: 1.0}
  connections:
    - {from: trolley.a, to: plant.a_suspension}
controller: {name: osc, step: 0.002, gains: {preset: crane-osc}, nominal: {L1: 3.7, L2: 0.45, L3: 1.0, m_hook: 5.0, m_load: 22.0}}

logging: {rate: 50}
expect:
  - {signal: 'plant.q[7]', stat: abs_max, compare: crane_uncontrolled.yaml, gt: 1.0, note: "ours, against the paper's Figs 21-22: the controlled load swings more than the uncontrolled one (the VI.B gains are unstable in our model)"}
  - {signal: 'plant.q[7]', stat: abs_max, lt: 0.3, note: "ours: saturation bounds the swing"}
  - {kpi: saturated_fraction, ge: 0.2, note: "ours: the motors saturate (the growth is stopped there)"}
paper:
  figure: Figs 21-23
  source: "Section VI.B, sensitivity of Figs 21-22 to the hook mass"
  show:
    hook: {param: plant.m_hook}
    re: {linear: max_real, format: "+.2f"}
    omega: {linear: frequency, format: ".1f"}
    gain: {linear: min_stable_gain}
    q7: {signal: "plant.q[7]", format: ".3f"}
    q7_uncontrolled: {signal: "plant.q[7]", study: crane_uncontrolled, format: ".3f"}
    q3: {signal: "plant.q[3]", format: ".2f"}
    saturated: {kpi: saturated_fraction, format: ".0%"}
  finding: "VI.B gains, hook {hook} kg: unstable at rest, Re {re} 1/s at {omega} rad/s (stable with the wrench scaled down to {gain}); |q7| up to {q7} rad against {q7_uncontrolled} rad uncontrolled, |q3| up to {q3} rad, saturated {saturated}."
