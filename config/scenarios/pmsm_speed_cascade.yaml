description: >
  000 Sec. 6.4.3: the conventional speed-current cascade of the PMSM drive, the comparison of Fig. 6.6:
  pmsm_speed_ptc without the feedforward (u_o = 0, i_o = 0; the speed PI sees the profile itself, two samples
  late as the encoder's speed). Same drive, profile, PIs, decoupling and computation delay.
periods:
  T_u_s: 0.00014                 # 000 Sec. 6.4.3
duration_s: 0.21
plants:
  drive: {plant: pmsm_drive, truth: modelled}
blocks:
  trajectory:
    kind: trajectory
    plant: drive
    T_r_s: 0.00014
    profile: {kind: point_to_point, axis: omega_rad_per_s, start: 0.0, end: 100.0, duration_s: 0.042, order: 3}
    tolerance: {omega_rad_per_s: 1.0}
  reference:
    kind: feedforward
    plant: drive
    T_r_s: 0.00014
    reference: trajectory
    method: none                 # no feedforward: the reference is the speed loop's target
  servo:
    kind: feedback
    plant: drive
    T_y_s: 0.00014
    feedforward: reference
    controller: pmsm_cascade
    current_bandwidth_hz: 100.0
    speed_bandwidth_hz: 10.0
    speed_pi: cancelling
    decoupling: true
    speed_measurement: encoder
    computation_delay_samples: 1
