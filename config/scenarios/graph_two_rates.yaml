description: >
  Graph form, one plant driven by two controller blocks at different periods: the x/theta_y
  fine stage of 002 Sec. 3 with MIMO multirate feedforward, indices (2, 2) (T_r = 2 T_u), the
  7th-order 0 -> 100 um move in 20 ms of 002 Sec. 4.1, on a truth model with parameter errors,
  step disturbances and quantization. Feedback x (drives f_x_N) at T_y = T_u = 0.2 ms and
  feedback theta_y (drives tau_y_Nm) at T_y = 4 T_u = 0.8 ms: the plant steps by T_u, the x loop
  answers every tick, the theta_y loop every fourth with a block of 4 ticks.
periods:
  T_u_s: 0.0002                  # 002 Sec. 4.1
duration_s: 0.1
plants:
  xthy: {plant: xthy_stage, truth: modelled}
blocks:
  trajectory:
    kind: trajectory
    plant: xthy
    T_r_s: 0.0004                # T_f = N T_u, N = max(sigma) = 2
    profile: {kind: point_to_point, axis: x_m, start: 0.0, end: 1.0e-4, duration_s: 0.02, order: 7}
    tolerance: {x_m: 1.0e-7, theta_y: 1.0e-6}   # chosen: 100 nm, 1 urad
  feedforward:
    kind: feedforward
    plant: xthy
    T_r_s: 0.0004
    reference: trajectory
    method: mimo_ptc
    indices: [2, 2]
  feedback_x:
    kind: feedback
    plant: xthy
    T_y_s: 0.0002
    feedforward: feedforward
    drives: [f_x_N]
    controller: pid              # pole placement on the carriage (M_x1 + M_x2), 000 eq. (8.3)-(8.4)
    output: x_m
    bandwidth_hz: 60.0           # chosen
    mass_kg: 5.377
    viscosity: 0.0
  feedback_theta_y:
    kind: feedback
    plant: xthy
    T_y_s: 0.0008
    feedforward: feedforward
    drives: [tau_y_Nm]
    controller: pid              # pole placement on the pitching inertia J_theta_y
    output: theta_y
    bandwidth_hz: 15.0           # chosen: well below the 1/(2 T_y) = 625 Hz Nyquist rate of its loop
    mass_kg: 0.10
    viscosity: 0.0
