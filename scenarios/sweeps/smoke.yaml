# The smoke sweep CI runs: the built-in default system (scenario 2, composite controller) cut to
# 2 s, over the load mass and the estimator's noise seed: a grid of 3 x 2 = 6 runs.
#   slungload sweep scenarios/sweeps/smoke.yaml --out out/smoke
name: smoke
description: "default system, 2 s: plant.m_load x estimator seed"
base: default
set:
  simulation.duration: 2.0
  expect: []
grid:
  - {key: plant.m_load, values: [1.4, 14, 40]}
  - {key: estimator.seed, name: seed, values: [1, 2]}
keep_logs: failed
plots:
  map: {x: plant.m_load, y: seed, color: energy_metric}
