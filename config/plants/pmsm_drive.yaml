description: >
  The PMSM drive of 000 Ch. 6 (Table 6.1, Fig. 6.2), its q axis and shaft: L di/dt = v - R i - K_e w,
  J dw/dt = K_t i - B w, dtheta/dt = w. The input is the q voltage as the inverter's average over a carrier
  period, held over it (the ZOH that eq. (6.5) assumes: no PWM-level truth). The outputs are the q current,
  the speed and the encoder's angle; the speed loop's scenarios measure the speed as the encoder's two-sample
  difference (000 Sec. 6.4.3; the feedback law's speed_measurement: encoder). The tracked output is the speed
  (Sec. 6.4); pmsm_drive_current.yaml is the same drive with the current tracked (Sec. 6.3).
model: pmsm_drive
nominal:                         # 000 Table 6.1; how each printed unit was read: stage_cell.core.pmsm
  L_H: 0.130
  R_ohm: 5.15
  J_kg_m2: 4.0e-4
  B_N_m_s_per_rad: 3.0e-3        # printed "kg/(m s)": a viscous torque per speed, N m s/rad
  K_t_N_m_per_A: 0.44            # printed "mN m/A"; Sec. 6.4.4: K_t = 2 K_e, K_e = 0.22 V s/rad -> N m/A
  K_e_V_s_per_rad: 0.22
truth:
  parameters:                    # chosen (the text's drive is real; these errors are not in it): a warm winding
    R_ohm: 6.18                  # +20 % (copper, about 50 K above the nominal's temperature)
    L_H: 0.117                   # -10 % (saturation at the larger currents)
    J_kg_m2: 4.4e-4              # +10 % (a coupled load)
  output_quantization:
    theta_rad: 5.99211245267828e-06   # chosen: a 20-bit encoder, 2 pi / 2^20 rad (the text prints none)
travel_limits:                   # chosen: what the trajectories may ask of the tracked output
  omega_rad_per_s: [-400.0, 400.0]    # [rad/s], about 3800 rpm
  i_q_A: [-5.0, 5.0]                  # [A]
actuator_limits:
  v_q_V: 200.0                   # chosen: the inverter's largest q voltage [V] (the text prints no bus voltage)
