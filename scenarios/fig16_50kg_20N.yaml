# Sections V.F-G, Figs 16-18: 50 kg load, 20 N motors, V.B gains: the actuators saturate.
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
  - {kpi: stable, eq: true}
paper: {source: "Section V.F-G, Fig 16"}
