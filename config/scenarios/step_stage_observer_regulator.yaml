description: >
  Step stage, multirate vibration suppression PTC with the observer-regulator feedback of
  000 Sec. 2.9, eq. (2.22)-(2.24) (full-order observer of the plant and a step input
  disturbance, state feedback by pole placement) in place of the P-PI + disturbance observer
  of step_stage_multirate_vsptc_fb; same plant, truth model (parameter errors, step-type
  friction, 1 nm quantization), periods, move and feedforward. 000 Fig. 2.23: the error during
  acceleration is "dramatically suppressed".
plant: step_stage
truth: modelled
periods:
  T_u_s: 1/6000                  # 000 Sec. 2.6: T_u = T_y = T_r/4 = 1/6 ms
  T_y_s: 1/6000                  # the observer and regulator run at T_y = T_u
  T_r_s: 4/6000
duration_s: 0.8
trajectory:
  # as step_stage_multirate_vsptc_fb (000 Table 2.1 is not in the extracted text; chosen:
  # t_d = t_acc + t_con + t_dec = 0.5 s, the text's "acceleration and deceleration time 0 ~ 0.5 sec")
  kind: accel_cruise_decel
  axis: P_x
  start: 0.0
  distance: 0.2                  # A_ref [m]
  t_acc_s: 0.2
  t_con_s: 0.1
  t_dec_s: 0.2
feedforward:
  method: multirate_vsptc
  virtual_position: exact
feedback:
  # u = C2[z] (y_o - y), 000 eq. (2.24): observer eq. (2.19) on the ZOH nominal model at T_y with
  # x_e = [omega, theta, v_x, P_x, d_omega] (eq. (2.18), (2.20)), regulator u = F_p x_hat_p + F_d d_hat
  # (eq. (2.22)) with F_d = -1 (d_hat subtracted from u, Sec. 2.5.5, Fig. 2.13). No separate
  # disturbance_observer: d_hat is part of this law. The law places one repeated real pole per part.
  kind: observer_regulator
  output: P_x
  observer_pole_hz: 100.0        # 000 Sec. 2.5.5: the observer (2.19) has its poles at 100 Hz; Sec. 2.9 prints no other
  regulator_pole_hz: 100.0       # chosen (Sec. 2.9 prints no poles, "designed by pole placement to suppress the
                                 # resonance mode"): all four at 100 Hz, above the 70 Hz resonance, which becomes
                                 # well-damped real poles. Loop margins on the nominal ZOH plant 4.6 dB / 25 deg,
                                 # on the truth 6.1 dB / 32 deg. At 50 Hz the acceleration error is larger than the
                                 # P-PI's (4.3 um against 3.2 um); at 150 Hz 0.6 um with 4.0 dB / 20 deg.
metrics:
  tolerance: {P_x: 0.5e-6}       # 000 Sec. 2.6: 0.5 um
