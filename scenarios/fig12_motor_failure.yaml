# Section V.E, Fig 12: motors 2 and 6 fail at 2 s; the allocation (eq 10) redistributes the
# thrust over the four others and the full wrench stays attainable. Scenario 2, composite FL.
name: fig12_motor_failure
description: "Fig 12: motors 2 and 6 fail at 2 s"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
events:
  - {at: 2.0, set: {'actuator.motor_ok[2]': 0, 'actuator.motor_ok[6]': 0}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "paper (V.E, Fig 12): stabilization unaffected by the failure of motors 2 and 6"}
  - {signal: actuator.span_lost, stat: max, eq: 0, note: "ours: the four remaining motors still span the wrench space (the actuator FMU's test)"}
  - {signal: 'actuator.F_motor[2]', stat: abs_max, after: 2.01, eq: 0.0, note: "ours: the actuator FMU honours motor_ok: a failed motor gives no thrust"}
  - {signal: 'actuator.F_motor[6]', stat: abs_max, after: 2.01, eq: 0.0, note: "ours: as motor 2"}
  - {signal: 'plant.q[6]', stat: abs_max, after: 15.0, lt: 0.005, note: "paper: the load still settles (5 mrad)"}
paper:
  figure: Fig 12
  source: "Section V.E, Fig 12"
  claim: "stabilization performance unaffected by the failure"
