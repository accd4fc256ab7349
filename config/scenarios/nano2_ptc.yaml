description: >
  000 Sec. 9.5's second experiment on the 4-DOF Nano-stage II: multirate PTC on x (T_r = 2 T_u, on
  eq. (9.1)) with the feedback of Sec. 9.4.1 (PID on x at 10 Hz, I-PD on z / theta_x / theta_y at
  50 / 20 / 20 Hz), no decoupling term: the x error in the acceleration regions drops, theta_y still
  follows the x acceleration (Fig. 9.8(b)). Same move and truth model as nano2_ptc_decoupling.
periods:
  T_u_s: 0.0002                  # 000 Table 9.1: T_u = T_y = 0.2 ms
duration_s: 4.0
plants:
  stage: {plant: nano_stage2, truth: modelled, coordinates: nano_stage2}
blocks:
  trajectory:
    kind: trajectory
    plant: stage
    T_r_s: 0.0004                # 000 Table 9.1: T_r = 0.4 ms (n = 2, the order of eq. (9.1))
    profile: {kind: back_and_forth, axis: x, start: 0.0, distance: 0.1, t_acc_s: 0.5, t_con_s: 0.5,
              t_dec_s: 0.5, dwell_s: 0.5}   # 000 Fig. 9.7; the 0.1 m stroke (0.1 m/s) is chosen
    tolerance: {x: 1.0e-8, z: 1.0e-8, theta_x: 1.0e-7, theta_y: 1.0e-7}   # chosen settling bands [m, rad]
  x_feedforward:
    kind: feedforward
    plant: stage
    T_r_s: 0.0004
    reference: trajectory
    method: multirate_vsptc      # 000 Sec. 9.4.2: PTC on x
    axis: x
    input: u_x
    model: diagonal              # on P_x of eq. (9.1), the model 000 designs on
  servo:
    kind: coordinate_servo
    plant: stage
    T_y_s: 0.0002
    feedforward: x_feedforward
    loops:                       # 000 Sec. 9.4.1
      x: {input: u_x, controller: pid, bandwidth_hz: 10.0}
      z: {input: u_z, controller: i_pd, bandwidth_hz: 50.0}
      theta_x: {input: u_theta_x, controller: i_pd, bandwidth_hz: 20.0}
      theta_y: {input: u_theta_y, controller: i_pd, bandwidth_hz: 20.0}
