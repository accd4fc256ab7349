description: >
  000 Ch. 5 check: the multirate PWM PTC (Sec. 5.4, "Proposed") alone, feedforward only, on a truth
  that is the PWM-hold model eq. (5.3) itself (nano_stage_pwm_hold): it tracks the reference exactly at
  every frame T_r = 3 T_u (n = 3, eq. (5.8)). The move: 1 um in 2 ms (Spec. 2's positioning time, Sec. 5.6;
  Table 5.4 is missing, A_ref chosen: it needs about 24 V of the 42 V linear range V_dc / sqrt(2)).
periods:
  T_u_s: 0.0002                  # 000 Sec. 5.2: the carrier period
duration_s: 0.006
plants:
  stage: {plant: nano_stage_pwm_hold, truth: modelled}
blocks:
  trajectory:
    kind: trajectory
    plant: stage
    T_r_s: 0.0006                # n = 3: the order of eq. (5.7)
    profile: {kind: point_to_point, axis: y, start: 0.0, end: 1.0e-6, duration_s: 0.002, order: 5}
    # 000 Sec. 5.6: a 5th-order move, Spec. 2's t_d = 2 ms; A_ref = 1 um chosen (Table 5.4 is not in the text)
    tolerance: {y: 1.0e-7}       # 000 Sec. 5.6: the 100 nm position error tolerance
  feedforward:
    kind: feedforward
    plant: stage
    T_r_s: 0.0006
    reference: trajectory
    method: multirate_pwm_ptc
    axis: y
    input: dT_q_s
    model: diagonal              # eq. (5.7)-(5.10) without G_vib (the resonance is the VSF's, Sec. 5.5)
  q_axis:
    kind: feedback
    plant: stage
    T_y_s: 0.0002
    feedforward: feedforward
    drives: [dT_q_s]
    controller: none             # feedforward only: the check of eq. (5.3)
  d_axis:
    kind: feedback
    plant: stage
    T_y_s: 0.0002
    feedforward: feedforward     # it gives no u_o on d: u_d = 0 (no d current wanted)
    drives: [dT_d_s]
    controller: none
