# A cut of the region-of-attraction campaign (roa_initial_states.yaml): its first 60 random
# initial states (every joint uniform in +-0.3 rad at rest, seed 2025), CA-FL with the paper's
# V.B gains and 20 N motors only, 20 s each: 60 runs (about 2 min on 2 workers). Measured: 8
# stable, 9 unstable (the swing doubles under saturated motors and the out-of-plane joints
# grow; bounded over 20 s), 43 diverged (a joint past pi rad: the yaw spins; 5 of them then
# blew up until the plant FMU failed); none marginal or undecided.
#   slungload sweep scenarios/sweeps/roa_ca_fl_60.yaml --out out/roa60 --workers 2
name: roa_ca_fl_60
description: "region of attraction, CA-FL only: q uniform in +-0.3 rad, 60 states"
base: default
set:
  expect: []
  controller.name: composite
  controller.gains.preset: sim-fl
random:
  samples: 60
  seed: 2025
  axes:
    - {key: initial_state.q, uniform: [-0.3, 0.3], size: 7}
keep_logs: none
plots:
  map: {x: "initial_state.q[0]", y: "initial_state.q[3]", color: max_abs_rad.q3}
