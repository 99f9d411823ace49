# Ours, not the paper's: the indoor experiment set-up (9 N motors, composite approach with PD
# slow, controller at 500 Hz, load 1.4 kg) with the V.B simulation PD gains (sim-pd) instead of
# the experiment's gains of VI.A.  The paper states its simulated plant has the parameters of
# the indoor system, so the V.B PD set is the one gain set known to stabilize this plant; with it
# the loop at rest has largest Re -0.38 1/s at 500 Hz and stays stable when the wrench is scaled
# down to 0.1 (which saturation amounts to), whereas the VI.A set is unstable (+5.27 1/s,
# see indoor_known_load).
name: indoor_known_load_sim_pd
description: "Indoor set-up: 9 N motors, 500 Hz, V.B PD gains (ours), load 1.4 kg"
simulation: {duration: 30.0, step: 0.001}
parameters:
  plant.m_load: 1.4
  actuator.F_max: 9.0
initial_state:
  q: [0.15, 0.2, 0.1, 0.0, 0.0, -0.1, -0.15]
controller: {name: composite, step: 0.002, gains: {preset: sim-pd}, nominal: {m_load: 1.4}}
logging: {rate: 50}
expect:
  - {kpi: stability, eq: stable, note: "ours: the V.B PD gains stabilize the indoor set-up"}
  - {signal: actuator.saturated, stat: max, after: 1.0, lt: 0.5, note: "ours: the 9 N motors saturate only during the first second"}
paper:
  figure: Fig 20
  source: "Section VI.A set-up with the Section V.B PD gains (ours)"
  show:
    stability: {kpi: stability}
    t6: {kpi: response_time_s.q6}
    t7: {kpi: response_time_s.q7}
    force: {kpi: max_motor_force_N, format: ".1f"}
  finding: "the indoor set-up with the V.B PD gains: {stability}, q6 / q7 settle in {t6} / {t7} s, motors at most {force} N."
