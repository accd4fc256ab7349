kind: pmsm_robustness
description: >
  000 Sec. 6.4.5 (Fig. 6.9-6.13) as numbers: the robustness of the proposed speed control (multirate speed PTC
  feeding i_0 and u_0 to the cascade) to a 50 % inertia error, with the speed PI of eq. (6.10) (cancelling the
  mechanical pole) and of eq. (6.18)-(6.19) (not).
parameters:                      # 000 Table 6.1; units as read in stage_cell.core.pmsm's docstring
  L_H: 0.130
  R_ohm: 5.15
  J_kg_m2: 4.0e-4
  B_N_m_s_per_rad: 3.0e-3        # printed "kg/(m s)": a viscous torque per speed
  K_t_N_m_per_A: 0.44            # printed "mN m/A"; Sec. 6.4.4: K_t = 2 K_e
  K_e_V_s_per_rad: 0.22
current_loop_hz: 100.0           # 000 Sec. 6.4.5: "Speed control and current control bandwidths ... 10 Hz and 100 Hz"
speed_loop_hz: 10.0
inertia_factor: 1.5              # 000 Sec. 6.4.5: "an inertia J variation of +50 %"
damping: 1.0                     # 000 eq. (6.20): zeta_cl = 1
feedforward_factors: [0.5, 0.75, 1.25, 1.5]   # 000 Sec. 6.4.4: each parameter from -50 % to +50 %
profile:                         # chosen: a third-order speed profile (Sec. 6.4.3 prints no numbers)
  final_rad_per_s: 100.0
  rise_s: 0.05
  duration_s: 0.3
  step_s: 1.0e-4
singlerate_check_period_s: 1.4e-4   # 000 Sec. 6.4.3: the speed loop's control period (the ZOH zero of eq. (6.8))
current_loop_check:              # 000 Sec. 6.3.3: "A bandwidth of 1000 Hz ... cannot be practically achieved ... 5-kHz"
  bandwidth_hz: 1000.0
  carriers_hz: [5000.0, 10000.0]
  delay_samples: 1               # the computation delay the cell's scenarios model
