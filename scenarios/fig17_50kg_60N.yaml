# Sections V.F-G, Figs 16-18: 50 kg load, 60 N motors, V.B gains.
name: fig17_50kg_60N
description: "50 kg load, 60 N motors, V.B gains"
simulation: {duration: 20.0, step: 0.001}
parameters:
  plant.m_load: 50.0
  actuator.F_max: 60.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.F, Fig 17): with 60 N motors the 50 kg response is like the nominal one"}
paper:
  figure: Fig 17
  source: "Section V.F-G, Fig 17"
