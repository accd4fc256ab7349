description: >
  x/theta_y fine stage, MIMO multirate feedforward with generalized controllability
  indices (sigma_1, sigma_2) = (4, 0) (002 Sec. 2.2, 4.2, Fig. 11):
  7th-order 0 -> 100 um in 20 ms for x_m, theta_y reference 0, T_u = 200 us,
  feedforward only, nominal plant. T_r = T_f = N T_u with N = max(sigma) = 4.
plant: xthy_stage
truth: nominal
periods:
  T_u_s: 0.0002                  # 002 Sec. 4.1
  T_y_s: 0.0002
  T_r_s: 0.0008                  # T_f = N T_u
duration_s: 0.04
trajectory:
  kind: point_to_point
  axis: x_m
  start: 0.0
  end: 1.0e-4                    # 002 Sec. 4.1: 0 um -> 100 um
  duration_s: 0.02               # 002 Sec. 4.1: in 20 ms
  order: 7
feedforward:
  method: mimo_ptc
  indices: [4, 0]
feedback:
  kind: none                     # 002 Sec. 4.1: C_fb = 0 in the simulation
