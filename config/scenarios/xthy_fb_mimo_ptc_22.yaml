description: >
  x/theta_y fine stage with a 20 Hz PID on x_m and on theta_y (002 Sec. 4.1: "C_fb[z_s] is a PID
  controller designed as 20 Hz closed-loop pole for all six-DOF ... in all the methods"), feedforward
  the proposed MIMO multirate feedforward with generalized controllability indices
  (sigma_1, sigma_2) = (2, 2) (002 Sec. 2.2, eq. (16)); the move and feedforward of xthy_mimo_ptc_22: 7th-order 0 -> 100 um in 20 ms
  for x_m, theta_y reference 0, T_u = T_y = 200 us. One of the three runs of 002 Sec. 4.3, Fig. 14
  (xthy_fb_conventional_1, xthy_fb_conventional_2, xthy_fb_mimo_ptc_22).
  Truth: the modelling error 002 names for the experiment's x_m result (Sec. 4.1, 4.3), g_12 =
  x_m / tau_y 10 % larger than the model's (chosen amount), the other paths exact, ideal sensors
  (config/plants/xthy_stage_g12_error.yaml). The design model is xthy_stage's.
  PID: 000 eq. (8.3) by pole placement on each axis' G_2 (the `i_pd` law: the same three terms on
  e = y_o - y, kinds/feedback.py), all four closed-loop poles at s = -2 pi 20 rad/s
  (core/feedback.py pid_pole_placement), Tustin at T_y.
periods:
  T_u_s: 0.0002                  # 002 Sec. 4.1
duration_s: 0.04                 # as xthy_mimo_ptc_22
plants:
  xthy: {plant: xthy_stage_g12_error, truth: modelled}
blocks:
  trajectory:
    kind: trajectory
    plant: xthy
    T_r_s: 0.0004                # T_f = N T_u, N = max(sigma) = 2
    profile: {kind: point_to_point, axis: x_m, start: 0.0, end: 1.0e-4, duration_s: 0.02, order: 7}  # 002 Sec. 4.1
  feedforward:
    kind: feedforward
    plant: xthy
    T_r_s: 0.0004
    reference: trajectory
    method: mimo_ptc
    indices: [2, 2]
  feedback_x:
    kind: feedback
    plant: xthy
    T_y_s: 0.0002                # 002 Sec. 4.1: T_y = T_u
    feedforward: feedforward
    drives: [f_x_N]
    controller: i_pd             # PID on e = y_o - y, poles placed on G_2 of x: 1 / ((M_x1 + M_x2) s^2 + C_x1 s + K_x1)
    output: x_m
    bandwidth_hz: 20.0           # 002 Sec. 4.1: 20 Hz closed-loop pole
    mass_kg: 5.377               # M_x1 + M_x2, 002 Table 1
    viscosity: 300.0             # C_x1 [N s/m], 002 Table 1
    stiffness: 6000.0            # K_x1 [N/m], 002 Table 1
  feedback_theta_y:
    kind: feedback
    plant: xthy
    T_y_s: 0.0002                # 002 Sec. 4.1: T_y = T_u
    feedforward: feedforward
    drives: [tau_y_Nm]
    controller: i_pd             # PID on e = y_o - y, poles placed on G_2 of theta_y (002 eq. (18) without the M_x2 L_g2 x'' coupling)
    output: theta_y
    bandwidth_hz: 20.0           # 002 Sec. 4.1: 20 Hz closed-loop pole
    mass_kg: 0.1137853           # M_x2 L_g2^2 + J_theta_y [kg m^2], 002 Table 1
    viscosity: 1.6               # C_theta_y [N m s/rad], 002 Table 1
    stiffness: 1202.650737495    # K_theta_y - M_x2 L_g2 g [N m/rad], 002 Table 1, eq. (18)
