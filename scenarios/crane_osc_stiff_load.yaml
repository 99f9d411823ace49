# Section VI.B, Figs 21-23: the overhead crane set-up: L1 = 3.7 m, L2 = 0.45 m, 22 kg load,
# motors limited to 75 % of 20 N. Choices the paper does not give (varied in the
# crane_sensitivity_* scenarios): hook mass 15.0 kg, L3 = 1.0 m, and the operator's motion: the
# trolley shuttles 2 m along x and back at up to 0.5 m/s, 0.5 m/s2, dwelling 2 s, 3 cycles.
# Ours, not the paper's: K_pl = 200, K_dl = 20 instead of VI.B's 2 and 0.002 (linearized at rest:
# max Re -0.08 1/s; the VI.B set: +1.11).  Everything else as crane_osc_controlled.
name: crane_osc_stiff_load
description: "Overhead crane moved back and forth, OSC with stiffer load gains K_pl = 200, K_dl = 20 (ours)"
simulation: {duration: 30.0, step: 0.001}
parameters:
  plant.L1: 3.7
  plant.L2: 0.45
  plant.L3: 1.0
  plant.m_hook: 15.0
  plant.m_load: 22.0
  actuator.F_max: 15.0
system:
  blocks:
    trolley:
      python: shuttle
      step: 0.001
      options: {distance: 2.0, v_max: 0.5, a_max: 0.5, dwell: 2.0, cycles: 3, start: 1.0}
  connections:
    - {from: trolley.a, to: plant.a_suspension}
controller: {name: osc, step: 0.002, gains: {preset: crane-osc, K_pl: [200, 200], K_dl: [20, 20]}, nominal: {L1: 3.7, L2: 0.45, L3: 1.0, m_hook: 15.0, m_load: 22.0}}

logging: {rate: 50}
expect:
  - {signal: 'plant.q[7]', stat: abs_max, compare: crane_osc_controlled.yaml, lt: 0.5, note: "ours: the stiffer load gains stabilize the loop and cut the swing of the VI.B gains by more than half"}
  - {signal: 'plant.q[7]', stat: abs_max, compare: crane_uncontrolled.yaml, gt: 1.0, note: "ours, against the paper's Figs 21-22: even so the controlled load swings more than without control"}
paper:
  figure: Figs 21-23
  source: "Section VI.B, Figs 21-22 (controlled)"
  show:
    re: {linear: max_real, format: "+.3f"}
    q7: {signal: "plant.q[7]", format: ".3f"}
    saturated: {kpi: saturated_fraction, format: ".0%"}
  finding: "with K_pl = 200, K_dl = 20 (ours): Re {re} 1/s at rest, |q7| up to {q7} rad, saturated {saturated}."
