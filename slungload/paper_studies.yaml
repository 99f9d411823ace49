# The studies of Das et al. (T-ASE 2025) that `slungload report` expects (slungload/paper.py).
# figures: the paper's figures and tables in its order; a study joins the one its scenario's
#   paper.figure names. columns: the table of the figure, one row per study (its paper.row), each of
#   our quantities beside the paper's number (paper.kpis at the same key, or paper.values[show]).
#   analyses: computed across the figure's studies that have paper.kpis (slungload/report.py).
# studies: every scenario name the report expects; one it cannot find is listed at the top of the report.
figures:
  - figure: Table II
    title: "stabilization KPIs (ours / paper)"
    claim: "The composite (CA) and superposition (SA) controllers stabilize scenarios 1 and 2 of Table I with the KPIs below."
    columns:
      - {label: "response q6 (s)", kpi: response_time_s.q6}
      - {label: "response q7 (s)", kpi: response_time_s.q7}
      - {label: "peak q6 (rad)", kpi: peak_rad.q6, format: ".3f"}
      - {label: "peak q7 (rad)", kpi: peak_rad.q7, format: ".3f"}
      - {label: "energy metric", kpi: energy_metric, format: ".0f"}
      - {label: "max motor force (N)", kpi: max_motor_force_N, format: ".1f"}
      - {label: "saturated", kpi: saturated_fraction, format: ".2%"}
      - {label: "initial \\|F\\| command (N)", measure: initial_command, format: ".0f"}
    analyses: [initial_command, response_time, fl_gap, peak, energy]
    notes:
      - "**Peak (definition).** The largest |q - q_eq| after it first changes sign (the overshoot past the run's own equilibrium), as the paper defines it; the paper's S2 (CA) value for q6, 0.107 rad, exceeds the initial 0.1 rad."
      - "**Model.** Cables are uniform slender rods; the paper's Simulink model is not published (rod inertia, hook, damping unknown). We use no joint damping."
  - figure: Table III
    title: "omnidirectional 8-rotor vs planar 6-rotor platform (ours / paper)"
    claim: "The response time and the peak of the omnidirectional and the planar platforms are nearly identical; the omnidirectional one consumes more energy (Fig 10)."
    columns:
      - {label: "response q6 (s)", kpi: response_time_s.q6}
      - {label: "response q7 (s)", kpi: response_time_s.q7}
      - {label: "peak q6 (rad)", kpi: peak_rad.q6, format: ".3f"}
      - {label: "peak q7 (rad)", kpi: peak_rad.q7, format: ".3f"}
      - {label: "energy metric", kpi: energy_metric, format: ".0f"}
      - {label: "energy vs planar", show: energy_vs_planar, format: "+.1%", paper_format: "+.2%"}
    analyses: [paper_consistency]
    notes:
      - "**Omnidirectional platform.** The allocation is the paper's A_o (eq 35: SAM's, scaled down to our platform), as the actuator FMU `actuator_omni8` uses it; the held F_z, tau_x, tau_y are weighted (x100) rather than hard constraints (the paper keeps the planar 3-D wrench, Section V.D, without saying how the other three are held); the 8 motors share the same 20 N limit."
  - {figure: Fig 7, title: "the non-zero equilibrium of V.C"}
  - {figure: Fig 9, title: "constant wind on the platform"}
  - {figure: Fig 11, title: "wind ramp with a 5 kg load, without and with integral action"}
  - {figure: Fig 12, title: "motor failures"}
  - {figure: Fig 13, title: "the estimator in the loop"}
  - {figure: Fig 14, title: "load mass different from the controller's model"}
  - figure: Fig 16
    title: "50 kg load with 20 N motors"
  - {figure: Fig 17, title: "heavy loads with stronger motors"}
  - {figure: Fig 18, title: "heavy loads with the V.G tuned gains"}
  - {figure: Fig 20, title: "the indoor experiment (VI.A)"}
  - {figure: Figs 21-23, title: "the overhead crane (VI.B)"}
studies:
  - table2_s1_ca
  - table2_s1_sa
  - table2_s2_ca
  - table2_s2_ca_pd
  - table2_s2_sa
  - table2_s2_sa_pd
  - beyond_lqr_s2
  - table3_s1_omni
  - table3_s2_omni
  - fig07_nonzero_equilibrium
  - fig09_wind_5ms
  - fig09_wind_10ms
  - fig11a_wind_no_integral
  - fig11b_wind_integral
  - fig12_motor_failure
  - fig13_estimator_L1_065
  - fig13_estimator_L1_075
  - fig13_estimator_L1_085
  - fig13_estimator_eq33
  - fig14_load_0p14kg
  - fig14_load_14kg
  - fig16_50kg_20N
  - fig17_50kg_60N
  - fig17_100kg_120N
  - fig18_50kg_tuned
  - fig18_50kg_tuned_kds65
  - fig18_100kg_tuned_kds65
  - indoor_known_load
  - indoor_unknown_load
  - indoor_known_load_sim_pd
  - crane_uncontrolled
  - crane_osc_controlled
  - crane_osc_stiff_load
  - crane_sensitivity_hook_5kg
  - crane_sensitivity_hook_30kg
  - crane_osc_rotor_failure
