description: >
  Step stage, singlerate vibration suppression PTC (Tustin-discretized N(s), 000 eq. (2.10)-(2.12),
  Fig. 2.17 "proposed method 1") with the P-PI feedback (000 Sec. 2.5.1) and the disturbance observer
  (000 Sec. 2.5.5, poles at 100 Hz), on the truth model with parameter errors, step-type friction and
  1 nm quantization (000 Sec. 2.7): step_stage_multirate_vsptc_fb with the single-rate feedforward.
plant: step_stage
truth: modelled
periods:
  T_u_s: 1/6000
  T_y_s: 1/6000
  T_r_s: 4/6000
duration_s: 0.8
trajectory:
  kind: accel_cruise_decel
  axis: P_x
  start: 0.0
  distance: 0.2
  t_acc_s: 0.2
  t_con_s: 0.1
  t_dec_s: 0.2
feedforward:
  method: singlerate_vsptc
feedback:
  kind: pppi                     # 000 Sec. 2.5.1: P + LPF position loop, PI + lead velocity loop
  output: P_x
  velocity_output: omega
  kp_pos: 30000.0                # chosen: (rad/s of motor speed)/m of position error
  lpf_hz: 300.0
  kv: 0.4                        # chosen: N m/(rad/s); position bandwidth ~11 Hz, all poles damped
  integral_hz: 5.0
  lead_zero_hz: 60.0
  lead_pole_hz: 100.0
  disturbance_observer:
    measured_output: P_x
    pole_hz: 100.0               # 000 Sec. 2.5.5: observer poles at 100 Hz
metrics:
  tolerance: {P_x: 0.5e-6}       # 000 Sec. 2.6: 0.5 um
