description: >
  000 Sec. 6.4 (Fig. 6.5): the proposed speed control of the PMSM drive. The multirate PTC on eq. (6.12)-(6.13)
  (x = [w, w'], T_u = T_y = T_r / 2 = 140 us) gives the voltage u_o and, through eq. (6.14), the nominal current
  i_o; the cascade (current PI eq. (6.2) at 100 Hz with back-EMF decoupling, speed PI eq. (6.10) at 10 Hz)
  works on the errors only. The speed is the encoder's two-sample difference, two samples late, compared with
  w_o two samples late (Sec. 6.4.3). pmsm_speed_cascade is the same drive and profile without the feedforward.
periods:
  T_u_s: 0.00014                 # 000 Sec. 6.4.3: carrier and control period 140 us
duration_s: 0.21                 # the 42 ms speed-up and the 10 Hz loop's settling after it
plants:
  drive: {plant: pmsm_drive, truth: modelled}
blocks:
  trajectory:
    kind: trajectory
    plant: drive
    T_r_s: 0.00028               # T_r = 2 T_u: n = 2, the order of eq. (6.8)
    # 000 Sec. 6.4.3: "a third-order polynomial"; 0 -> 100 rad/s in 42 ms chosen (300 T_u; the text prints no
    # numbers): at most 3.4 A and about 80 V on Table 6.1's drive
    profile: {kind: point_to_point, axis: omega_rad_per_s, start: 0.0, end: 100.0, duration_s: 0.042, order: 3}
    tolerance: {omega_rad_per_s: 1.0}   # chosen: 1 rad/s
  feedforward:
    kind: feedforward
    plant: drive
    T_r_s: 0.00028
    reference: trajectory
    method: multirate_vsptc      # the plain multirate PTC: eq. (6.8) has a constant numerator (002 Sec. 2.1)
  servo:
    kind: feedback
    plant: drive
    T_y_s: 0.00014
    feedforward: feedforward
    controller: pmsm_cascade
    current_bandwidth_hz: 100.0  # 000 Sec. 6.4.3
    speed_bandwidth_hz: 10.0     # 000 Sec. 6.4.3
    speed_pi: cancelling         # eq. (6.10)
    decoupling: true             # Sec. 6.3.1
    speed_measurement: encoder   # Sec. 6.4.3: the difference of two encoder positions
    computation_delay_samples: 1 # chosen: the voltage of sample k is applied at k + 1 (a stated model)
