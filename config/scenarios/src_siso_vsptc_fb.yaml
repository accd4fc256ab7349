description: >
  Nano-stage (Table 8.1, 0.6 ms dead time, 1 nm encoders), tracking of the table position X2 as in
  000 Fig. 8.12-8.13: SISO PID x notch (000 Sec. 8.4.1), 5 Hz, multirate VSPTC + feedback. The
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
  method: multirate_vsptc        # 000 Fig. 8.13 "VSPTC + FB" (Sec. 2.5.4), T_r = 4 T_u
  virtual_position: exact
feedback:
  kind: pid_notch                # 000 Sec. 8.4.1, eq. (8.3)-(8.6): PID by pole placement x notch
  output: X2
  bandwidth_hz: 5.0              # 000 Sec. 8.5: SISO feedback bandwidth 5 Hz
  mass_kg: 13.0                  # 000 eq. (8.4): M + m (Table 8.1)
  viscosity: 24.0                # 000 Table 8.1: C
  notch:                         # 000 eq. (8.5) on the primary resonance (32.1 Hz, computed from the model)
    zeta: 0.5                    # chosen with depth: reproduces Table 8.2 nominal SISO 9.7 dB / 30.1 deg
    depth: 0.025
metrics:
  tolerance: {X2: 1.0e-6}        # chosen: 1 um settling band
