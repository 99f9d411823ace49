# Section V.E, Fig 9: a constant wind of 10 m/s on the platform only, along both x and y,
# modelled as the force the paper gives (7.9 N per axis, world axes) from t = 0;
# scenario 2, composite approach with FL slow.
name: fig09_wind_10ms
description: "Fig 9: wind 10 m/s (7.9 N on the platform along x and y)"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
disturbances:
  - {body: platform, profile: constant, value: [7.9, 7.9, 0.0]}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.E, Fig 9): robust to the wind: the loop stays stable"}
  - {signal: controller.F_x, stat: final, eq: -7.9, tol: 0.079, note: "paper: the commanded x force settles at an offset equal to the wind load, 7.9 N (within 1 %; the cables take the rest at the small residual lean)"}
  - {signal: controller.F_y, stat: final, eq: -7.9, tol: 0.079, note: "paper: as F_x, along y"}
  - {kpi: response_time_s.q6, compare: fig09_wind_5ms.yaml, ge: 0.9, le: 1.1, note: "paper: similar time-domain specifications for both wind speeds (response times within 10 %)"}
paper:
  figure: Fig 9
  source: "Section V.E, Fig 9"
  claim: "the commanded wrench settles at an offset equal to the wind load (7.9 N per axis)"
