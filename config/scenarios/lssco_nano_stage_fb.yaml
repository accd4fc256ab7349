description: >
  The Table 7.1 stage of 000 Ch. 7 (0.1 um encoder, one T_u input dead time) in a P-PI loop whose
  velocity loop uses the long-sampling short-cycle observer (000 eq. (7.16)-(7.19), N = 4)
  estimated from the quantized position, instead of a measured velocity.
plant: lssco_stage
truth: modelled
periods:
  T_u_s: 1/2000                  # 000 Table 7.1
  T_y_s: 1/2000
  T_r_s: 1/2000
duration_s: 0.6
trajectory:
  kind: point_to_point
  axis: X
  start: 0.0
  end: 1.0e-3                    # chosen: a 1 mm move in 0.2 s
  duration_s: 0.2
  order: 7
  t_start_s: 0.05
feedforward:
  method: conventional           # rigid-body M s^2 + B s (000 eq. (2.9)) on the Table 7.1 model
feedback:
  kind: pppi                     # 000 Sec. 2.5.1
  output: X
  velocity_output: V             # replaced by the observer's estimate below
  kp_pos: 60.0                   # chosen: (m/s)/m, position bandwidth ~10 Hz
  lpf_hz: 200.0
  kv: 2500.0                     # chosen: N/(m/s), velocity bandwidth kv/(2 pi M) ~ 28 Hz
  integral_hz: 2.0
  lead_zero_hz: 40.0
  lead_pole_hz: 400.0
  velocity_observer:
    kind: lssco                  # 000 Sec. 7.4.2-7.4.3: LSSCO on the minimum-order observer
    measured_output: X
    N: 4
    poles_hz: [223.0, 1.5]       # the continuous poles of config/designs/lssco_nano_stage.yaml
    compensate_disturbance: false
metrics:
  tolerance: {X: 1.0e-6}         # chosen: 10 encoder counts
