# Sections V.F-G, Figs 16-18: 50 kg load, 60 N motors, the V.G tuned gains (superposition).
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
  - {kpi: stable, eq: true}
paper: {source: "Section V.F-G, Fig 18"}
