# A third-party crane FMU (py-crane's MobileCrane, built with pythonfmu) slews and carries the
# suspension point of our plant: the boom tip position (crane.boom.end, at the crane's 100 Hz)
# is differentiated twice into the plant's a_suspension (at 1 kHz, held between crane steps).
# The vendor passes angles in degrees: our slew_rate port (rad/s) maps onto its
# der(pedestal.boom[2]) with scale pi/180. Needs the optional extra (pip install py-crane).
# Choices the paper does not give: an 8 m boom at 90 deg, slewing at 10 deg/s from 0.2 s,
# no control (the uncontrolled swing), plant at rest.
name: crane_slew
description: Vendor crane FMU slewing, moving the plant's suspension point; no control.
requires: [py-crane, pythonfmu, component-model, pint]
simulation: {duration: 1.5, step: 0.001}
system:
  blocks:
    crane:
      fmu: dist:py-crane/examples/MobileCrane.fmu
      step: 0.01
      allow_execution_tool: true   # pythonfmu FMUs run in this Python interpreter
      mapping:
        slew_rate: {variable: "der(pedestal.boom[2])", scale: 0.017453292519943295}
    tip_acc: {python: second_derivative, step: 0.01, options: {size: 3}}
  connections:
    - {from: crane.boom.end, to: tip_acc.x}
    - {from: tip_acc.d2x, to: plant.a_suspension}
controller: {name: none}
events:
  - at: 0.2
    set: {crane.slew_rate: 0.17453292519943295}
logging: {rate: 100}
expect:
  - {signal: 'crane.boom.end[1]', stat: final, lt: 7.99, note: "ours: the vendor crane FMU slews its tip off the x axis (the chain runs)"}
  - {signal: tip_acc.d2x, stat: abs_max, gt: 0.05, note: "ours: the second-derivative block sees the tip accelerate"}
  - {signal: plant.q, stat: abs_max, gt: 1.0e-4, note: "ours: the suspension motion swings the plant"}
  - {signal: plant.q, stat: abs_max, lt: 0.5, note: "ours: a gentle slew swings it by less than 0.5 rad"}
