description: >
  Gantry stage scan of 000 Sec. 2.8 (Table 2.2(a): v_const = 600 mm/s, t_acc = 0.706 s),
  conventional rigid-body feedforward (eq. (2.9)) with P-PI feedback on the truth model with modelling
  error; settling time t_set into s_range = +-1000 counts after t_acc.
plant: gantry_stage
truth: modelled
periods:
  T_u_s: 1/3000                  # 000 Sec. 2.8: T_y = T_u = 1/3 ms
  T_y_s: 1/3000
  T_r_s: 4/3000                  # T_r = 4 T_u (fourth-order plant)
duration_s: 1.8
trajectory:
  kind: scan
  axis: X2
  v_const: 0.6                   # 000 Table 2.2(a) [m/s]
  t_acc_s: 0.706                 # 000 Table 2.2(a) [s]
feedforward:
  method: conventional
feedback:
  kind: pppi                     # 000 Sec. 2.5.1 / 2.8: P-PI cascade, ~3 Hz position bandwidth
  output: X2
  velocity_output: V2
  kp_pos: 18.0                   # chosen: (m/s)/m; position bandwidth 2.7 Hz (Sec. 2.5.1: ~3 Hz)
  lpf_hz: 100.0
  kv: 1000.0                     # chosen: N/(m/s); closed loop stable on nominal and truth
  integral_hz: 0.5
  lead_zero_hz: 5.0
  lead_pole_hz: 200.0
metrics:
  tolerance: {X2: 0.5e-6}        # 000 Table 2.2(a): s_range = +-1000 counts of 0.5 nm
