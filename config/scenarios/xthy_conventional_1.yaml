description: >
  x/theta_y fine stage, 002 conventional method 1 (SISO multirate feedforward per axis on the 2nd-order models G_2, coupling ignored, Fig. 4(a)),
  same move as xthy_mimo_ptc_*; T_r = 2 T_u (second-order SISO models).
plant: xthy_stage
truth: nominal
periods:
  T_u_s: 0.0002
  T_y_s: 0.0002
  T_r_s: 0.0004
duration_s: 0.04
trajectory:
  kind: point_to_point
  axis: x_m
  start: 0.0
  end: 1.0e-4
  duration_s: 0.02
  order: 7
feedforward:
  method: independent_siso_ptc
feedback:
  kind: none
