description: >
  6-DOF large-scale high-precision scan stage of 003 Sec. 2.1 / 2.3 (FPD lithography, air-bearing
  floated, gravity canceller): inputs (f_x, f_y, tau_z, f_z, tau_x, tau_y), outputs
  (x, y, theta_z, z, theta_x, theta_y). 003 prints no model, only the FRF (Fig. 2); these numbers are
  chosen to have what the text states: second-order rigid-body diagonal terms below about 10 Hz
  (003 Sec. 2.3), resonances above, and weak off-diagonal coupling (decoupled "by the mechanical
  design and the thrust distribution", Sec. 2.3) from small actuator/sensor offsets and the mode
  shapes. Only stage_cell.design.peak_filter_data reads this file for the peak filter design: it
  writes the FRF data (ZOH at T_u, as measured by the digital controller) that the design reads.
model: scan_stage_6dof
nominal:
  # rigid body (chosen: a large FPD stage of several hundred kg; inertias of a ~2 m x 2 m table)
  m_x_kg: 800.0
  m_y_kg: 500.0
  J_z_kg_m2: 300.0
  m_z_kg: 500.0
  J_x_kg_m2: 150.0
  J_y_kg_m2: 200.0
  # air-bearing / VCM damping (chosen: small, pole below 1 Hz)
  c_x_N_s_per_m: 200.0
  c_y_N_s_per_m: 150.0
  c_theta_z_N_m_s_per_rad: 60.0
  c_z_N_s_per_m: 2000.0
  c_theta_x_N_m_s_per_rad: 400.0
  c_theta_y_N_m_s_per_rad: 500.0
  # gravity canceller stiffness (chosen: suspension modes near 2 Hz, below the ~10 Hz limit)
  k_z_N_per_m: 79000.0           # sqrt(k/m)/2pi = 2.0 Hz
  k_theta_x_N_m_per_rad: 37000.0 # 2.5 Hz
  k_theta_y_N_m_per_rad: 38000.0 # 2.2 Hz
  # thrust-distribution and sensor offsets (chosen: a few cm; give interaction index ~0.1 near crossover)
  h_fx_m: 0.05                   # x-thrust line above the centre of gravity: tau_y += h_fx f_x
  a_fx_m: 0.02                   # lateral x-thrust offset: tau_z -= a_fx f_x
  h_fy_m: 0.04                   # tau_x -= h_fy f_y
  a_fy_m: 0.03                   # tau_z += a_fy f_y
  d_fz_m: 0.01                   # tau_y -= d_fz f_z
  l_x_m: 0.03                    # Abbe offset of the x encoder: x_meas = x + l_x theta_y
  l_y_m: 0.02                    # y_meas = y - l_y theta_x
  b_z_m: 0.02                    # z_meas = z - b_z theta_y
  # collocated flexible modes (chosen: above 10 Hz as in Fig. 2, small enough that the fixed
  # controller keeps g_m = 4 dB / Phi_m = 20 deg without a peak filter, 003 Sec. 4.2)
  mode1_hz: 65.0                 # x / theta_y rocking of the table
  mode1_zeta: 0.03
  mode1_mass: 8000.0             # effective modal mass in x [kg]
  mode1_x: 1.0
  mode1_y: 0.05
  mode1_theta_z: 0.02
  mode1_z: 0.05
  mode1_theta_x: 0.02
  mode1_theta_y: 0.3
  mode2_hz: 120.0                # y / theta_x bending
  mode2_zeta: 0.02
  mode2_mass: 6000.0             # effective modal mass in y [kg]
  mode2_x: 0.1
  mode2_y: 1.0
  mode2_theta_z: 0.2
  mode2_z: 0.05
  mode2_theta_x: 0.3
  mode2_theta_y: 0.05
  mode3_hz: 210.0                # z / theta torsion
  mode3_zeta: 0.015
  mode3_mass: 5000.0             # effective modal mass in z [kg]
  mode3_x: 0.05
  mode3_y: 0.05
  mode3_theta_z: 0.1
  mode3_z: 1.0
  mode3_theta_x: 0.4
  mode3_theta_y: 0.4
truth:
  output_noise_std:
    x: 2.0e-9                    # chosen: 2 nm laser-interferometer noise (white, seeded)
  noise_seed: 3
  # 003 Sec. 4.2 / Fig. 9, 17: repetitive disturbance while scanning. 003 Sec. 4.2 on its source: "The
  # main reason of the disturbance in the frequency range of from 5 Hz to 10 Hz is the vibrations from
  # a coarse stage and a ground transmitted through the gravity canceller [24]" (cogging is named only
  # as an example of a repetitive disturbance of the scan stage, Sec. 2.2, not for this band).
  periodic_input_disturbances:
    - {input: f_x, amplitude_N: 0.8, frequency_hz: 6.54, phase_deg: 0.0}   # the peak: 003 Sec. 4.2 w_x = 41.1 rad/s,
    - {input: f_x, amplitude_N: 0.25, frequency_hz: 5.3, phase_deg: 40.0}  # where the error spectrum is largest;
    - {input: f_x, amplitude_N: 0.3, frequency_hz: 7.6, phase_deg: 110.0}  # all four: coarse-stage / ground
    - {input: f_x, amplitude_N: 0.2, frequency_hz: 9.1, phase_deg: 200.0}  # vibration (003 Sec. 4.2: 5-10 Hz)
travel_limits:
  x: [-0.1, 1.8]                 # [m] (chosen: a long FPD scan stroke)
