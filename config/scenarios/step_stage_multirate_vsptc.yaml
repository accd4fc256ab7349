description: >
  Step stage, multirate vibration suppression PTC, feedforward only, nominal plant
  (000 Sec. 2.6, Fig. 2.16 "proposed method 2"). Perfect tracking at every T_r.
plant: step_stage
truth: nominal
periods:
  T_u_s: 1/6000                  # 000 Sec. 2.6: T_u = T_y = T_r/4 = 1/6 ms
  T_y_s: 1/6000
  T_r_s: 4/6000
duration_s: 0.8
trajectory:
  # 000 Table 2.1 is not in the extracted text; chosen: a 200 mm sixth-order move with
  # t_d = t_acc + t_con + t_dec = 0.5 s (the text's "acceleration and deceleration time
  # 0 ~ 0.5 sec"), followed by 0.3 s of positional settling.
  kind: accel_cruise_decel
  axis: P_x
  start: 0.0
  distance: 0.2                  # A_ref [m]
  t_acc_s: 0.2
  t_con_s: 0.1
  t_dec_s: 0.2
feedforward:
  method: multirate_vsptc
  virtual_position: exact        # 000 Sec. 2.5.4: the offline exact convolution option
feedback:
  kind: none
metrics:
  tolerance: {P_x: 0.5e-6}       # 000 Sec. 2.6: tracking error tolerance 0.5 um
