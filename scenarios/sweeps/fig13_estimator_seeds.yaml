# Fig 13 over noise seeds: the full EKF in the loop (fig13_estimator_L1_075.yaml) for the three
# cable-length guesses and estimator seeds 1-4: 12 runs. The base scenario's expectations
# (L1_hat within 1 cm after 10 s, the load settled) become the table's expect_ok and
# expect_failed columns; by hand, 10 of the 12 held.
#   slungload sweep scenarios/sweeps/fig13_estimator_seeds.yaml --out out/fig13_seeds
name: fig13_estimator_seeds
description: "Fig 13: full EKF in the loop over L1 guesses and noise seeds"
base: ../fig13_estimator_L1_075.yaml
grid:
  - {key: estimator.L1_guess, values: [0.65, 0.75, 0.85]}
  - {key: estimator.seed, name: seed, range: {start: 1, stop: 4}}
keep_logs: failed
