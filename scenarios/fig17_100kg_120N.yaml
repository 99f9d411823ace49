# Sections V.F-G, Figs 16-18: 100 kg load, 120 N motors, V.B gains.
name: fig17_100kg_120N
description: "100 kg load, 120 N motors, V.B gains"
simulation: {duration: 20.0, step: 0.001}
parameters:
  plant.m_load: 100.0
  actuator.F_max: 120.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stable, eq: true}
paper: {source: "Section V.F-G, Fig 17"}
