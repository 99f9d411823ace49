# The region of attraction over initial states (issue 13): 200 random initial states, every
# joint uniform in +-0.3 rad at rest, the same 200 for each of four controllers (CA-FL, SA-FL,
# CA-PD with the paper's V.B gains and 20 N motors, and our LQR), 20 s each: 800 runs.
# A new user's first try was five such states (`samples: 5`): all five end unstable with the
# paper's gains, while Table I's states (q4 = q5 = 0) are fine. Measured with this file cut to
# `samples: 5` and CA-FL / LQR (2 workers, 39 s): CA-FL 4 unstable and 1 failed (at 15.6 s the
# estimator FMU's EKF, in the default system although the feedback is the true state, went NaN
# and ended the run), LQR 5 of 5 stable.
#   slungload sweep scenarios/sweeps/roa_initial_states.yaml --out out/roa
# (not run in CI: about 800 x 6 s of CPU on this machine). summary.md gives each controller's
# stable share ("Stable share by `controller`"); kpi_vs_*.png show which joints matter.
name: roa_initial_states
description: "region of attraction: q uniform in +-0.3 rad, CA-FL, SA-FL, CA-PD, LQR"
base: default
set:
  expect: []
grid:
  - zip:
      - {key: controller.name, name: controller, values: [composite, superposition, composite, lqr]}
      - {key: controller.gains.preset, name: gains, values: [sim-fl, sim-fl, sim-pd, lqr]}
random:
  samples: 200
  seed: 2025
  axes:
    - {key: initial_state.q, uniform: [-0.3, 0.3], size: 7}
keep_logs: failed
plots:
  map: {x: "initial_state.q[0]", y: "initial_state.q[3]", color: energy_metric}
