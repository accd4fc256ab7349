description: >
  nano2_ptc_decoupling with the linear motors' force ripple of 000 Sec. 9.5: the 2nd harmonic of their
  unbalanced three phases makes the x error vibrate at 5 Hz in the constant-velocity regions
  (Fig. 9.8(b)). Modelled as it arises, periodic in each mover's position (x1, x2): a 20 mm period
  (chosen, the text gives the 5 Hz at the chosen 0.1 m/s cruise, not the motors' pole pitch) is the
  5 Hz line at the cruise and sweeps through lower frequencies in the accelerations.
  `stagecell analyze` of its bag shows the line in the x error spectrum.
periods:
  T_u_s: 0.0002                  # 000 Table 9.1: T_u = T_y = 0.2 ms
duration_s: 4.0
plants:
  stage:
    plant: nano_stage2
    truth: modelled
    coordinates: nano_stage2
    truth_additions:             # 000 Sec. 9.5: "vibrating at 5 Hz ... unbalanced three phase of the linear motors"
      # chosen: 1 mA per motor (0.04 N from the 20 N/A pair; amplitude_N is in the input's unit, A here), a 20 mm
      # period in the motor's own position: 0.1 m/s / 0.02 m = 5 Hz at the cruise
      position_periodic_input_disturbances:
        - {input: u_x1_A, position_output: x1, wavelength_m: 0.02, amplitude_N: 0.001}
        - {input: u_x2_A, position_output: x2, wavelength_m: 0.02, amplitude_N: 0.001}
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
    decoupling:                  # 000 Sec. 9.4.2, Fig. 9.6
      - {from: u_x, to: u_theta_y, output: theta_y}
