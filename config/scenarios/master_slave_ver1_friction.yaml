description: >
  000 Ch. 3, Ver. 1 (real position FB, Fig. 3.1(a)): the slave's reference is the master's measured
  position; the slave has feedback only (60 Hz PID), u_s = C_2s (y_m - y_s). The master (ball-screw
  stage, T_dim = 1 ms) runs a multirate PTC with a 30 Hz PID. The master's ball screw has Coulomb
  friction (0.02 N m) that no model knows; 1 nm encoders.
  Table 3.1 is missing from the text: the move is chosen as 100 mm in 0.4 s (5th-order polynomial,
  000 eq. (2.41)) starting at 0.1 s.
periods:
  T_u_s: 0.001                   # 000 eq. (3.20): T_u = T_y = 1 ms for both stages
duration_s: 0.8
plants:
  master:
    plant: master_ball_screw_stage
    truth: modelled
    truth_additions:             # 000 Sec. 3.7: the ball screw's nonlinear friction, not in the nominal model
      coulomb_friction:
        - {input: tau_Nm, velocity_output: V, value: 0.02, smoothing_velocity: 1.0e-4}   # [N m], [m/s]
      output_quantization: {X: 1.0e-9}                # 1 nm encoder
  slave:
    plant: slave_nano_stage
    truth: modelled
    truth_additions:
      output_quantization: {X: 1.0e-9}                # 1 nm encoder
synchronization:                 # the sync metric: y_m - y_s, 000 Sec. 3.6's measure of every constitution
  master: master
  slave: slave
  tolerance: 1.0e-7              # [m] chosen (Ch. 3 prints none): settled once |y_m - y_s| stays within 0.1 um
blocks:
  trajectory:
    kind: trajectory
    plant: master
    T_r_s: 0.002                 # T_r = n_m T_u (second-order plant)
    profile: {kind: point_to_point, axis: X, start: 0.0, end: 0.1, duration_s: 0.4, order: 5, t_start_s: 0.1}
    tolerance: {X: 0.5e-6}       # [m] chosen: the 0.5 um band of 000 Sec. 2.6
  master_ptc:
    kind: feedforward
    plant: master
    T_r_s: 0.002
    reference: trajectory
    method: multirate_vsptc
  master_pid:
    kind: feedback
    plant: master
    T_y_s: 0.001
    feedforward: master_ptc
    feedforward_lead_s: 0.001    # T_dim: u_o goes out 1 ms early, the delayed master receives it on time
    controller: pid              # 000 Sec. 3.6: pole placement, 30 Hz (mass from the nominal model)
    bandwidth_hz: 30.0
  sync:
    kind: synchronizer
    plant: slave
    master: master
    T_y_s: 0.001
    method: measured_position    # the master's measured position y_m[k], in the same tick
  slave_pid:
    kind: feedback
    plant: slave
    T_y_s: 0.001
    reference: sync              # closes on the master's measured position
    controller: pid              # 000 Sec. 3.6: pole placement, 60 Hz
    bandwidth_hz: 60.0
