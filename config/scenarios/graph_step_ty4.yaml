description: >
  Graph form, one loop whose feedback runs slower than the input: the step stage of 000 Sec. 2.7
  with multirate vibration suppression PTC (T_u = T_r/4 = 1/6 ms) and the P-PI feedback at
  T_y = 4 T_u = 2/3 ms, so every input block carries 4 ticks (the lockstep's n_y > 1 path).
  Truth model with parameter errors, friction and 1 nm quantization; no disturbance observer
  (it runs at T_u).
periods:
  T_u_s: 1/6000                  # 000 Sec. 2.7: T_u = 1/6 ms
duration_s: 0.8
plants:
  step: {plant: step_stage, truth: modelled}
blocks:
  trajectory:
    kind: trajectory
    plant: step
    T_r_s: 4/6000                # T_r = 4 T_u (fourth-order plant)
    profile:
      kind: accel_cruise_decel   # 000 Sec. 2.7: 200 mm in 0.5 s
      axis: P_x
      start: 0.0
      distance: 0.2
      t_acc_s: 0.2
      t_con_s: 0.1
      t_dec_s: 0.2
    tolerance: {P_x: 0.5e-6}     # 000 Sec. 2.6: 0.5 um
  feedforward:
    kind: feedforward
    plant: step
    T_r_s: 4/6000
    reference: trajectory
    method: multirate_vsptc
    virtual_position: exact
  feedback:
    kind: feedback
    plant: step
    T_y_s: 4/6000                # T_y = 4 T_u: one measurement and one input block of 4 ticks per T_y
    feedforward: feedforward
    controller: pppi             # 000 Sec. 2.5.1, the gains of step_stage_multirate_vsptc_fb
    output: P_x
    velocity_output: omega
    kp_pos: 30000.0
    lpf_hz: 300.0
    kv: 0.4
    integral_hz: 5.0
    lead_zero_hz: 60.0
    lead_pole_hz: 100.0
