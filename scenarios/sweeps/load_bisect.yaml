# Fig 14-15 as a nonlinear campaign: the largest load mass the composite controller (FL slow,
# V.B gains, nominal model 1.4 kg, 20 N motors) keeps stable, bisected in [1, 200] kg to 0.1 kg
# on the full 20 s run of the default system (about 13 runs, one after another); `linear: true`
# puts the linear analysis' limit for the same system beside it (closed-loop eigenvalues at
# rest, as `slungload analyze` sweeps m_load).
#   slungload sweep scenarios/sweeps/load_bisect.yaml --out out/load_bisect
name: load_bisect
description: "largest stable plant.m_load, composite controller, nonlinear runs"
base: default
set:
  expect: []
bisect: {key: plant.m_load, low: 1.0, high: 200.0, tol: 0.1, linear: true}
keep_logs: none
