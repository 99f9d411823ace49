# Section VI.B, Figs 21-23: the overhead crane set-up: L1 = 3.7 m, L2 = 0.45 m, 22 kg load,
# motors limited to 75 % of 20 N. Choices the paper does not give (varied in the
# crane_sensitivity_* scenarios): hook mass 15.0 kg, L3 = 1.0 m, and the operator's motion: the
# trolley shuttles 2 m along x and back at up to 0.5 m/s, 0.5 m/s2, dwelling 2 s, 3 cycles.
# Overhead crane moved back and forth, no control
name: crane_uncontrolled
description: "Overhead crane moved back and forth, no control"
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
controller: {name: none}

logging: {rate: 50}
expect:
  - {signal: 'plant.q[2]', stat: abs_max, gt: 0.01, note: "paper (VI.B, Figs 21-22): the crane motion swings the uncontrolled system"}
paper:
  figure: Figs 21-23
  source: "Section VI.B, Figs 21-22 (uncontrolled)"
