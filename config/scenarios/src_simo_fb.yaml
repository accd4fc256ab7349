description: >
  Nano-stage (Table 8.1, 0.6 ms dead time, 1 nm encoders), tracking of the table position X2 as in
  000 Fig. 8.12-8.13: SIMO self resonance cancellation (000 Sec. 8.4.2), 20 Hz, feedback only. The
  target trajectory of Fig. 8.12 is not printed; chosen: a 7th-order 10 mm move in 0.2 s.
plant: nano_stage
truth: modelled
periods:
  T_u_s: 0.0002                  # 000 Sec. 8.5: control period 200 us
  T_y_s: 0.0002
  T_r_s: 0.0008
duration_s: 0.5
trajectory:
  kind: point_to_point
  axis: X2
  start: 0.0
  end: 0.01                      # chosen (Fig. 8.12 is missing)
  duration_s: 0.2
  order: 7
  t_start_s: 0.05
feedforward:
  method: none                   # feedback only (000 Fig. 8.13 "FB")
feedback:
  kind: src_simo                 # 000 Sec. 8.4.2: self resonance cancellation, eq. (8.19)-(8.24)
  output: X2
  auxiliary_output: X1           # the carriage encoder
  bandwidth_hz: 20.0             # 000 Sec. 8.5: SIMO feedback bandwidth 20 Hz
  hpf_hz: 1.0                    # 000 Sec. 8.5: 1 Hz high-pass filter on the carriage channel
metrics:
  tolerance: {X2: 1.0e-6}        # chosen: 1 um settling band
