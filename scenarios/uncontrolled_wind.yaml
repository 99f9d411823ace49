# The plant alone (no control) from scenario 2's initial state, with a wind ramp on the platform
# from 1 s over 0.5 s and a crane trolley acceleration step at 1.5 s. A smoke test of the
# orchestrator: every section of a scenario file in use, expectations on signals and KPIs.
name: uncontrolled_wind
description: Plant only, zero wrench, wind ramp on the platform, suspension step.
simulation: {duration: 2.0, step: 0.001}
parameters:
  plant.m_load: 1.4
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: none, step: 0.002}
disturbances:
  - {body: platform, profile: ramp, value: [3.8, 0.0, 0.0], start: 1.0, duration: 0.5}
events:
  - at: 1.5
    set:
      plant.a_suspension: [0.2, 0.0, 0.0]
logging: {rate: 100}
expect:
  - {signal: 'plant.q[1]', stat: abs_max, le: 0.5, note: "uncontrolled swing stays bounded"}
  - {signal: 'disturbance_plant_F_wind_platform.value[1]', stat: final, eq: 3.8, tol: 1.0e-12}
  - {signal: 'controller.F_x', stat: abs_max, eq: 0.0}
  - {kpi: stable, eq: false, note: "without control nothing settles"}
