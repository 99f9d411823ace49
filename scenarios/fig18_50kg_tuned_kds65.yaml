# Ours, not the paper's: the V.G tuned set with the yaw derivative gain read as 65.1 instead of
# the printed 651.  Every other V.G gain is the sim-pd gain times about 3.47 (P) or 3.25 (D); the
# yaw D gain alone is 32.6 x 20.  As printed, 651 N m s/rad on the platform's yaw inertia
# (I_zz = 0.0682 kg m2) puts a closed-loop pole at -651 / 0.0682 = -9545 rad/s, which a 1 kHz
# zero-order-hold controller cannot realize (discrete loop unstable for dt > 2 I_zz / K = 0.21
# ms; see fig18_50kg_tuned).  With 65.1 the fastest pole is at -1090 rad/s and the loop at 1 kHz
# is stable (largest |z| = 0.9996, Re -0.36 1/s).
name: fig18_50kg_tuned_kds65
description: "50 kg load, 60 N motors, V.G tuned gains with yaw D gain 65.1 (ours), superposition"
simulation: {duration: 20.0, step: 0.001}
parameters:
  plant.m_load: 50.0
  actuator.F_max: 60.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: superposition, step: 0.001, gains: {preset: tuned-50kg, K_ds: [9744, 9744, 65.1]}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "ours: the V.G set with the yaw D gain read as 65.1 is stable"}
paper:
  figure: Fig 18
  source: "Section V.G, Fig 18 (yaw D gain 65.1: ours)"
  show:
    stability: {kpi: stability}
  finding: "the V.G set with the yaw D gain read as 65.1: {stability} at 50 kg."
