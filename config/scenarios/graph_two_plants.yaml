description: >
  Graph form, two plant instances in one cell, each with its own trajectory, feedforward and
  feedback, in lockstep at the cell's T_u = 1/6 ms: the step stage of 000 Sec. 2.7 (multirate
  VSPTC with P-PI feedback and disturbance observer) and the gantry scan of 000 Sec. 2.8
  (multirate VSPTC with P-PI feedback), the gantry here at T_u = T_y = 1/6 ms and T_r = 4 T_u
  (the seed runs it at 1/3 ms). Metrics name the outputs `step.P_x` and `gantry.X2`.
periods:
  T_u_s: 1/6000
duration_s: 1.0
plants:
  step: {plant: step_stage, truth: modelled}
  gantry: {plant: gantry_stage, truth: modelled}
blocks:
  step_trajectory:
    kind: trajectory
    plant: step
    T_r_s: 4/6000
    profile: {kind: accel_cruise_decel, axis: P_x, start: 0.0, distance: 0.2, t_acc_s: 0.2, t_con_s: 0.1,
              t_dec_s: 0.2}      # 000 Sec. 2.7
    tolerance: {P_x: 0.5e-6}     # 000 Sec. 2.6
  step_feedforward:
    kind: feedforward
    plant: step
    T_r_s: 4/6000
    reference: step_trajectory
    method: multirate_vsptc
  step_feedback:
    kind: feedback
    plant: step
    T_y_s: 1/6000
    feedforward: step_feedforward
    controller: pppi             # the gains of step_stage_multirate_vsptc_fb
    output: P_x
    velocity_output: omega
    kp_pos: 30000.0
    lpf_hz: 300.0
    kv: 0.4
    integral_hz: 5.0
    lead_zero_hz: 60.0
    lead_pole_hz: 100.0
    disturbance_observer: {measured_output: P_x, pole_hz: 100.0}   # 000 Sec. 2.5.5
  gantry_trajectory:
    kind: trajectory
    plant: gantry
    T_r_s: 4/6000
    profile: {kind: scan, axis: X2, v_const: 0.6, t_acc_s: 0.706}  # 000 Table 2.2(a)
    tolerance: {X2: 0.5e-6}      # 000 Table 2.2(a): s_range
  gantry_feedforward:
    kind: feedforward
    plant: gantry
    T_r_s: 4/6000
    reference: gantry_trajectory
    method: multirate_vsptc
  gantry_feedback:
    kind: feedback
    plant: gantry
    T_y_s: 1/6000
    feedforward: gantry_feedforward
    controller: pppi             # the gains of gantry_multirate_vsptc
    output: X2
    velocity_output: V2
    kp_pos: 18.0
    lpf_hz: 100.0
    kv: 1000.0
    integral_hz: 0.5
    lead_zero_hz: 5.0
    lead_pole_hz: 200.0
