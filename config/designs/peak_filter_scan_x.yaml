kind: peak_filter
description: >
  Data-based peak filter design of 003 (Mae et al., Mechatronics): one peak filter on the x axis
  (main stroke) of the 6-DOF scan stage, designed from frequency response data only -- the MIMO
  plant P(j w_k), the fixed diagonal controller C(j w_k) and the scanning error of four regions --
  by maximizing alpha (003 eq. (18)) subject to (19)-(22), with the concave-convex procedure
  (eq. (23)-(28)) and a dichotomy on alpha (Sec. 4.2). cvxpy + Clarabel replace YALMIP + MOSEK.
  The data files are made by `python -m stage_cell.design.peak_filter_data` (the design never
  sees the model). The validation re-runs the scan through the offline engine without and with
  the filter in series with C_x (003 Fig. 16-17).
data:                            # relative to config/designs
  frd: data/peak_filter_scan_x/frd.npz
  scan_error: data/peak_filter_scan_x/scan_error.npz
axis: x                          # 003 Sec. 4.2: only x has a peak filter; F = 1 on the other axes
peak_frequency_hz: 6.54          # 003 Sec. 4.2: w_x = 41.1 rad/s, where the scanning error spectrum is largest
conditions:
  gain_margin_db: 4.0            # 003 Sec. 4.2: g_m (circle condition, eq. (14)-(15))
  phase_margin_deg: 20.0         # 003 Sec. 4.2: Phi_m
  beta_db: 6.0                   # 003 Sec. 4.2 / eq. (22) "0 <= beta eta <= rho <= 1": minimum peak gain rho/eta >= beta
                                 # (binds at 003's optimum, rho/eta = 6.00 dB; not at ours: see `binding` in --json)
  gershgorin_band: [0.5, 2.0]    # 003 Sec. 4.2: generalized Gershgorin bands on f_c/2 <= f < 2 f_c, lambda = 0 elsewhere
initial:                         # 003 Sec. 4.2: rho_x^ini, eta_x^ini (a feasible point)
  rho: 1.0e-2
  eta: 1.0e-3
alpha:                           # 003 Sec. 4.2: search range of alpha_x and the stopping rule
  min: 1.0e5
  max: 1.0e7
  stop_ratio: 1.01               # alpha_ng / alpha_ok <= 1.01
solver: CLARABEL                 # open solver in place of MOSEK (SCS also works)
implementation: tustin_prewarp   # the filter runs discretely at the data's sample time (Tustin, prewarped at the peak)
validation:
  scenario: data/peak_filter_scan_x/scan_x.yaml
  scan_regions: {count: 4, start_s: 4.0, length_s: 3.0}   # same regions as the design data (003 Sec. 4.2)
