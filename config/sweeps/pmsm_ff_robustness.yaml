description: >
  The robustness of the PMSM drive's multirate speed feedforward (000 Sec. 6.4.4, Fig. 6.7): each
  parameter the feedforward is designed on scaled from -50 % to +50 % of the plant file's nominal
  value (Table 6.1), one at a time, the plant and the feedback (current PI 100 Hz, speed PI 10 Hz)
  unchanged, on pmsm_speed_ptc (0 -> 100 rad/s in 42 ms) with the drive as designed (truth: nominal, so
  that each figure is that parameter's own effect: on the scenario's truth, whose R, L and J are off by
  chosen amounts, the nominal design already errs by 4.1 rad/s, and L and R sit within 20 % of that
  floor). The speed is still the encoder's two-sample difference. K_e is tied to K_t (Sec. 6.4.4: K_t =
  2 K_e): the K_t category scales both [K_t_N_m_per_A, K_e_V_s_per_rad]. Figure: the max speed
  error; the ranking orders the parameters by their worst max error over the factors. The text
  ranks K_t, J, L, then B and R ("robust against"); the summary and the plot say where the cell's
  order differs.
run: pmsm_speed_ptc
fixed:
  blocks.feedforward.design_model: {parameters: [J_kg_m2], factor: 1.0}   # the key the axes write into
  plants.drive.truth: nominal    # the drive of Table 6.1 itself: only the feedforward is wrong
axes:
  - key: blocks.feedforward.design_model.parameters
    name: parameter
    values:
      - [K_t_N_m_per_A, K_e_V_s_per_rad]
      - [J_kg_m2]
      - [L_H]
      - [B_N_m_s_per_rad]
      - [R_ohm]
    labels: [K_t, J, L, B, R]
  - key: blocks.feedforward.design_model.factor
    name: factor
    linspace: [0.5, 1.5, 11]     # -50 % .. +50 % in 10 % steps; holds the nominal design at 1.0
figures:
  max_speed_error_rad_per_s: metrics.omega_rad_per_s.max_error
  rms_speed_error_rad_per_s: metrics.omega_rad_per_s.rms_error
ranking:
  by: parameter
  figure: max_speed_error_rad_per_s
  text: [K_t, J, L, B, R]        # 000 Sec. 6.4.4's order, most sensitive first (B and R: "robust against")
  why: >
    how L and B rank depends on the profile (chosen: 0 -> 100 rad/s in 42 ms, a third-order
    polynomial) and on the figure (here the max speed error); the text prints neither its profile
    nor the values of Fig. 6.7.
