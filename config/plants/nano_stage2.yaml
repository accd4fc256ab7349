description: >
  The 4-DOF Nano-stage II of 000 Ch. 9 (Sec. 9.3, Fig. 9.1-9.2) at actuator and sensor level:
  the translation x on an air guide, driven by twin linear motors (inputs u_x1_A, u_x2_A, current
  references), and a table moved in z, theta_x and theta_y by four VCMs under its corners (u_z1_A ..
  u_z4_A). Six 1 nm linear encoders: x1, x2 on both sides of the table, z1 .. z4 beside the VCMs.
  The table pose x, z, theta_x, theta_y [m, m, rad, rad] is what the table sensors over the table
  evaluate (Sec. 9.3.1); no controller reads it, the metrics do. The transforms of eq. (9.2)-(9.3)
  are the controllers' (config/coordinates/nano_stage2.yaml), not the plant's.
  x and theta_y follow 002's equations of motion (17)-(18) with Table 1's fine-stage masses, the
  pitching spring K_theta_y and the centre-of-gravity offsets L_g2, L_m; the air guide has no x spring
  ("the friction is almost zero", Sec. 9.3.1), so x / u_x is eq. (9.1)'s b/(s^2 + a s) in its decoupled
  part, and the coupling G = theta_y / u_x (eq. (9.7)) is minimum phase with relative degree 2, as
  Sec. 9.4.2 states. It is third order, not sixth: with a free x axis theta_y does not see the x
  position pole, and 000 prints neither (9.7)'s coefficients nor what its further poles are.
  000 prints no coefficient of this stage: everything not marked 002 is chosen, as the comments say.
model: nano_stage2
nominal:
  M_x1_kg: 0.077                 # 002 Table 1
  C_x1_N_s_per_m: 20.0           # chosen: air guide and motor back-EMF (002's 300 is its air bearing's)
  M_x2_kg: 5.3                   # 002 Table 1
  J_theta_y_kg_m2: 0.10          # 002 Table 1
  C_theta_y_N_m_s_per_rad: 1.6   # 002 Table 1
  K_theta_y_N_m_per_rad: 1200.0  # 002 Table 1: the pitching spring
  L_m_m: -0.028                  # 002 Table 1: encoder line below the centre of gravity
  L_g2_m: -0.051                 # 002 Table 1: centre of gravity of the table
  L_fx_m: 0.0026                 # 002 Table 1's |L_fx|, sign chosen: with 002's -2.6 mm and no x spring G has a zero at +0.18 rad/s
  M_z_kg: 5.3                    # chosen: the table (002's fine stage mass)
  C_z_N_s_per_m: 60.0            # chosen
  K_z_N_per_m: 48000.0           # chosen: gravity canceller and VCM stiffness, z mode at 15.1 Hz
  J_theta_x_kg_m2: 0.08          # chosen
  C_theta_x_N_m_s_per_rad: 1.2   # chosen
  K_theta_x_N_m_per_rad: 800.0   # chosen: theta_x mode at 15.9 Hz (theta_y: 16.3 Hz)
  K_f_N_per_A: 20.0              # chosen: force constant of each linear motor
  K_v_N_per_A: 10.0              # chosen: force constant of each VCM
  vcm_span_x_m: 0.20             # chosen: VCMs at (+-0.10, +-0.08) m
  vcm_span_y_m: 0.16
  encoder_span_x_m: 0.18         # chosen: the VCM encoders sit inside the VCMs, at (+-0.09, +-0.07) m
  encoder_span_y_m: 0.14
  current_loop_hz: 0.0           # 000 Sec. 9.3.2: "the current loop is not included in this model"
  table_mode_hz: 0.0             # the design model is rigid (the mode's other numbers act only when it is > 0)
  table_mode_zeta: 0.02          # chosen
  table_mode_mass_kg: 1.0        # chosen: modal mass
  table_mode_sensor_shape: 0.8   # chosen: the encoders sit inside the VCMs
state_references:                # the MIMO PTC's state targets (002 eq. (27)): (axis, derivative order)
  - [x, 0]
  - [x, 1]
  - [theta_y, 0]
  - [theta_y, 1]
  - [z, 0]
  - [z, 1]
  - [theta_x, 0]
  - [theta_x, 1]
travel_limits:
  x: [-0.01, 0.11]               # [m] chosen: a 0.1 m stroke with margin
  z: [-0.0005, 0.0005]           # [m]
  theta_x: [-0.002, 0.002]       # [rad]
  theta_y: [-0.002, 0.002]       # [rad]
motion_limits:                   # chosen
  x: {velocity: 0.2, acceleration: 2.0}            # [m/s], [m/s^2]
actuator_limits:                 # chosen: amplifier limits
  u_x1_A: 5.0
  u_x2_A: 5.0
  u_z1_A: 3.0
  u_z2_A: 3.0
  u_z3_A: 3.0
  u_z4_A: 3.0
truth:                           # the scenarios with `truth: modelled`
  parameters:
    M_x2_kg: 5.459               # chosen: +3 % (payload)
    C_x1_N_s_per_m: 22.0         # chosen: +10 %
    J_theta_y_kg_m2: 0.104       # chosen: +4 %
    K_theta_y_N_m_per_rad: 1164.0  # chosen: -3 %
    K_f_N_per_A: 20.4            # chosen: +2 %
    K_v_N_per_A: 9.8             # chosen: -2 %
    current_loop_hz: 500.0       # 000 Sec. 9.3.2: the PI current loop is first order at 500 Hz
    table_mode_hz: 314.0         # 000 Fig. 9.4(a): the corners vibrate together at 314 Hz
  output_quantization:           # 000 Sec. 9.3.1: "the resolutions of all linear encoders are 1 nm/pulse"
    x1: 1.0e-9
    x2: 1.0e-9
    z1: 1.0e-9
    z2: 1.0e-9
    z3: 1.0e-9
    z4: 1.0e-9
