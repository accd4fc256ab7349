description: >
  A comparison none of the seeds ran on this stage: 002's MIMO PTC with the generalized controllability
  indices (2, 2) on the Nano-stage II's (x, theta_y), which inverts the coupling of x into theta_y
  instead of cancelling it with 000's decoupling term; the feedback of 000 Sec. 9.4.1 on all four axes.
  Same move and truth model as nano2_ptc_decoupling.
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
    method: mimo_ptc             # 002 Sec. 2.2: generalized controllability indices
    indices: [2, 2]              # (sigma_x, sigma_theta_y) = (2, 2): T_r = 2 T_u
    inputs: [u_x, u_theta_y]     # the (x, theta_y) part of the stage (002's x / theta_y stage)
    axes: [x, theta_y]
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
