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
  - {signal: plant.E_total, stat: range, before: 1.0, lt: 1.0e-10, note: "ours: without control, damping or wind the plant conserves its energy (RK4 at 1 ms: within 1e-10 J; the run drifts 2e-12 J)"}
  - {signal: plant.E_total, stat: range, after: 1.0, gt: 0.01, note: "ours: the wind and the suspension step do work on it"}
  - {signal: 'plant.q[1]', stat: abs_max, le: 0.5, note: "ours: the uncontrolled swing stays bounded"}
