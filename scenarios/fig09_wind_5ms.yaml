# Section V.E, Fig 9: a constant wind of 5 m/s on the platform only, along both x and y,
# modelled as the force the paper gives (3.8 N per axis, world axes) from t = 0;
# scenario 2, composite approach with FL slow.
name: fig09_wind_5ms
description: "Fig 9: wind 5 m/s (3.8 N on the platform along x and y)"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
disturbances:
  - {body: platform, profile: constant, value: [3.8, 3.8, 0.0]}
logging: {rate: 50}
expect:
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.05, note: "bounded near a shifted equilibrium"}
  - {signal: 'plant.qd', stat: abs_max, after: 18.0, lt: 0.01, note: "at rest again"}
paper:
  source: "Section V.E, Fig 9"
  note: "the commanded wrench settles at an offset equal to the wind load (3.8 N per axis)"
