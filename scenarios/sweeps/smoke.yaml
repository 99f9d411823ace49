# The smoke sweep CI runs: the built-in default system (scenario 2, composite controller) cut to
# 12 s (long enough to classify: the slowest swing, -0.34 1/s at 1.4 kg, needs four half-waves
# of about 1 s after the first half; at 2 s every run was `undecided`), over the load mass and the
# motors' force limit: a grid of 3 x 2 = 6 runs. The limit changes the result: at 40 kg the 20 N
# motors saturate and the swing grows (`unstable`), 60 N motors hold it (`stable`); 1.4 and 14 kg
# are stable with either (measured: 5 stable, 1 unstable).
#   slungload sweep scenarios/sweeps/smoke.yaml --out out/smoke
name: smoke
description: "default system, 12 s: plant.m_load x actuator.F_max"
base: default
set:
  simulation.duration: 12.0
  expect: []
grid:
  - {key: plant.m_load, values: [1.4, 14, 40]}
  - {key: actuator.F_max, name: F_max, values: [20.0, 60.0]}
keep_logs: failed
plots:
  map: {x: plant.m_load, y: F_max, color: energy_metric}
