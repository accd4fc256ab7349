description: >
  Fine stage of the 6-DOF high-precision stage, translation x and pitching theta_y
  (002 Sec. 3, Table 1, eq. (17)-(19), (27)-(28)). State [x_m, x_m', theta_y, theta_y'],
  inputs [f_x, tau_y], outputs [x_m, theta_y].
  The model follows the equations of motion (17)-(18) with x_m = x_g1 + L_m theta_y for
  eq. (19) (not printed); its g_12, g_21, g_22 and D(s) equal the printed (21)-(23) exactly.
  The printed g_11, eq. (20), differs: its constant term lacks K_theta_y (the equations
  give K_theta_y + L_fx L_m K_x1 - L_g2 M_x2 g); the model follows the equations of motion.
model: xthy_stage
nominal:
  M_x1_kg: 0.077                 # 002 Table 1
  C_x1_N_s_per_m: 300.0          # 002 Table 1
  K_x1_N_per_m: 6000.0           # 002 Table 1
  M_x2_kg: 5.3                   # 002 Table 1
  J_theta_y_kg_m2: 0.10          # 002 Table 1
  C_theta_y_N_m_s_per_rad: 1.6   # 002 Table 1
  K_theta_y_N_m_per_rad: 1200.0  # 002 Table 1
  L_m_m: -0.028                  # 002 Table 1
  L_g2_m: -0.051                 # 002 Table 1
  L_fx_m: -0.0026                # 002 Table 1
state_references:                # x_d is read from the reference: (axis, derivative order)
  - [x_m, 0]
  - [x_m, 1]
  - [theta_y, 0]
  - [theta_y, 1]
travel_limits:
  x_m: [-0.005, 0.005]           # [m]
  theta_y: [-0.01, 0.01]         # [rad]
motion_limits:                   # chosen: 002's 100 um / 20 ms move needs 11 mm/s and 1.9 m/s^2
  x_m: {velocity: 0.05, acceleration: 5.0}        # [m/s], [m/s^2]
  theta_y: {velocity: 0.1, acceleration: 50.0}    # [rad/s], [rad/s^2]
actuator_limits:                 # chosen (002 gives none): what the fine-stage voice coils deliver
  f_x_N: 50.0                    # [N]; 002's 100 um / 20 ms move needs about 12 N with indices (2, 2)
  tau_y_Nm: 5.0                  # [N m]
truth:                           # used only by scenarios with `truth: modelled` (the 002 ones use the nominal plant)
  parameters:
    M_x2_kg: 5.5                 # chosen: +3.8 % carriage mass (payload)
    K_theta_y_N_m_per_rad: 1080.0  # chosen: -10 % pitching stiffness
    C_theta_y_N_m_s_per_rad: 2.0   # chosen: +25 % pitching damping
  input_disturbances:
    - {input: f_x_N, time_s: 0.01, value: 0.2}      # chosen: a 0.2 N step force (cable drag) at 10 ms
    - {input: tau_y_Nm, time_s: 0.02, value: -0.01}  # chosen: a -0.01 N m step torque at 20 ms
  output_quantization:
    x_m: 1.0e-9                  # chosen: 1 nm linear encoder
    theta_y: 1.0e-8              # chosen: 10 nrad angle sensor
