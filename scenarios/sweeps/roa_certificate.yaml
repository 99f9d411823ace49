# The certificate of issue 22's goal: 400 random starts, every joint uniform in +-0.3 rad at rest,
# 20 N motors (the default actuator), 20 s each, for our LQR and the saturation-aware law (the
# same 400 starts for both): 800 runs. summary.md gives each controller's stable share with its
# Wilson 95 % interval; the goal is a share of at least 95 % with a lower bound of at least 0.90.
#   slungload sweep scenarios/sweeps/roa_certificate.yaml --out out/roa_cert --workers 2
# (not run in CI; about 90 s with 2 workers on this machine, docs/findings.md has the result).
name: roa_certificate
description: "stable share of +-0.3 rad starts with 20 N motors, 400 samples, LQR and saturation-aware"
base: default
set:
  expect: []
grid:
  - zip:
      - {key: controller.name, name: controller, values: [lqr, saturation_aware]}
      - {key: controller.gains.preset, name: gains, values: [lqr, saturation-aware]}
random:
  samples: 400
  seed: 20261224
  axes:
    - {key: initial_state.q, uniform: [-0.3, 0.3], size: 7}
keep_logs: none
