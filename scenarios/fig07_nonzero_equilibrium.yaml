# Section V.C, Fig 7: stabilization about the non-zero equilibrium the paper gives,
# q = [0, 0.19, 0, 0, 0.01, 0, -0.20] rad, from scenario 2's initial state; composite, FL slow.
name: fig07_nonzero_equilibrium
description: "Fig 7: composite controller stabilizing the non-zero equilibrium of V.C"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller:
  name: composite
  step: 0.001
  gains: {preset: sim-fl, reference: [0.0, 0.19, 0.0, 0.0, 0.01, 0.0, -0.20]}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.C, Fig 7): the composite controller stabilizes the non-zero equilibrium"}
  - {signal: 'plant.q[2]', stat: final, eq: 0.19, tol: 0.01, note: "paper: q2 reaches its reference 0.19 rad (ours within 5 %: V.C's point is no exact equilibrium of our model)"}
  - {signal: 'plant.q[7]', stat: final, eq: -0.20, tol: 0.01, note: "paper: q7 reaches its reference -0.20 rad"}
paper:
  figure: Fig 7
  source: "Section V.C, Fig 7"
