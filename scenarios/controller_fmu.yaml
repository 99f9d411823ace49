# The default system (scenario 2 of the paper, planar 6-rotor actuator) with our controller as an
# FMU in place of the Python block: `project:controller` is the default controller FMU of
# `slungload build` (composite, slow FL, the V.B gains, the paper's nominal model); for another
# law or gains, `slungload export-controller SCENARIO.yaml OUT.fmu` and `fmu: OUT.fmu`. The
# `controller:` section still names the law: the Python block it builds is wired by the contract
# names and then replaced by the FMU, which has the same ports. The run equals the default one.
name: controller_fmu
description: "Scenario 2 of the paper with the composite controller as an FMU (project:controller)"
simulation: {duration: 20.0, step: 0.001}
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.001, gains: {preset: sim-fl}}
system:
  blocks:
    controller: {fmu: "project:controller"}
logging: {rate: 50}
expect:
  - {kpi: stable, eq: true, note: "the whole system comes to rest, as with the Python controller"}
