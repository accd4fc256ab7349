description: >
  How the data of the peak filter design peak_filter_scan_x are made (the "pre-experiment" of
  003 Sec. 4.1): read only by `python -m stage_cell.design.peak_filter_data`, which is the only code
  that sees the 6-DOF model. The design reads the files it writes, never this file or the model.
plant: scan_stage_6dof           # config/plants/scan_stage_6dof.yaml (truth model = the "machine")
scan_scenario: scan_x.yaml       # relative to this folder: the x-axis scan without peak filter
frequency_grid:                  # 003 Sec. 4.2: 1000 points, log-spaced, 1 Hz .. 500 Hz
  start_hz: 1.0
  stop_hz: 500.0
  points: 1000
controllers:                     # the fixed diagonal controller C (003 eq. (3)): PID by pole placement
  # x comes from the scan scenario's feedback (the loop that is simulated); the other axes:
  y: {bandwidth_hz: 7.0, mass_kg: 500.0, viscosity: 150.0}
  theta_z: {bandwidth_hz: 6.0, mass_kg: 300.0, viscosity: 60.0}
  z: {bandwidth_hz: 10.0, mass_kg: 500.0, viscosity: 2000.0}
  theta_x: {bandwidth_hz: 9.0, mass_kg: 150.0, viscosity: 400.0}
  theta_y: {bandwidth_hz: 9.0, mass_kg: 200.0, viscosity: 500.0}
scan_regions:                    # 003 Sec. 4.2 / Fig. 3: four scan regions at constant velocity
  count: 4
  start_s: 4.0                   # after acceleration (0.5 s) and settling
  length_s: 3.0
outputs:
  frd: frd.npz                   # P(j w_k) 6x6, C(j w_k) 6, frequencies, sample time
  scan: scan_error.npz           # x-axis scanning error in the four regions (measured, T_u)
