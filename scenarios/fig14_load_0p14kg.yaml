# Section V.E, Fig 14: load mass 0.14 kg on the plant while the controller keeps its nominal
# 1.4 kg; scenario 2, composite approach with FL slow (the most model-dependent law).
name: fig14_load_0p14kg
description: "Fig 14: 0.14 kg load, nominal controller (1.4 kg)"
simulation: {duration: 20.0, step: 0.001}
parameters:
  plant.m_load: 0.14
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.E, Fig 14): stable with a tenth of the nominal load"}
paper:
  figure: Fig 14
  source: "Section V.E, Fig 14"
