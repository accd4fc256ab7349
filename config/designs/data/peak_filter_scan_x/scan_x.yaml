description: >
  Scan of the x axis (main stroke) of the 6-DOF scan stage, 003 Sec. 2.1 / 4.1 (Fig. 3): constant
  velocity 0.1 m/s, repetitive disturbances on f_x from the plant file's truth section (6.54 Hz peak,
  003 Sec. 4.2). The offline engine and the feedback kinds are SISO, so the x axis is simulated as a
  SISO loop: only f_x is driven (plant_channel), i.e. the x diagonal element of the 6-DOF model
  (with its couplings to the other outputs, whose loops are open here); the peak filter design
  itself uses the full 6x6 FRF data. stage_cell.design.peak_filter_data runs this scan without the
  peak filter to make the design's error data; the design runs it again with the designed filter
  in series with C_x (feedback.series_filter) to show the reduction (003 Fig. 17).
plant: scan_stage_6dof
plant_channel: {input: f_x, output: x}
truth: modelled
periods:
  T_u_s: 1/4000                  # chosen: 4 kHz servo rate; the FRF data are taken at this rate
  T_y_s: 1/4000
  T_r_s: 1/4000
duration_s: 16.0                 # acceleration 0.5 s, 3.5 s settling, four 3 s scan regions
trajectory:
  kind: scan
  axis: x
  v_const: 0.1                   # 003 Fig. 3: 0.1 m/s scanning velocity
  t_acc_s: 0.5
  start: 0.0
feedforward:
  method: conventional           # rigid-body mass/viscosity feedforward of the x diagonal term
feedback:
  kind: pid                      # the fixed controller C_x (003 Sec. 4.2: PID ...; here a PID by pole placement)
  output: x
  bandwidth_hz: 8.0              # chosen: gain crossover ~11.6 Hz, so 6.54 Hz lies in f_c/2 .. f_c
  mass_kg: 800.0                 # rigid-body design model of the x axis (plant file m_x_kg)
  viscosity: 200.0               # plant file c_x_N_s_per_m
