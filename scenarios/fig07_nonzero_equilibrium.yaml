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
  - {signal: 'plant.q[2]', stat: final, eq: 0.19, tol: 0.01, note: "q2 reaches its reference"}
  - {signal: 'plant.q[7]', stat: final, eq: -0.20, tol: 0.01}
paper: {source: "Section V.C, Fig 7"}
