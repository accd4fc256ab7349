description: >
  nano_pwm_proposed_ff with the vibration suppression filter VSF = G_vib^-1 (000 eq. (5.13)) in series on
  the feedforward input, Tustin prewarped at the 670 Hz resonance at T_u (Sec. 5.5; the prewarp frequency
  and the placement on u_o are chosen: Fig. 5.11 is missing): "good positioning ... without residual
  vibrations" (Sec. 5.6, Fig. 5.14).
periods:
  T_u_s: 0.0002                  # 000 Sec. 5.2: the carrier period
duration_s: 0.02                 # the move and 18 ms after it
plants:
  stage: {plant: nano_stage_pwm, truth: modelled}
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
    vibration_suppression_filter:
      prewarp_hz: 670.0          # chosen: the resonance of eq. (5.12)
  q_axis:
    kind: feedback
    plant: stage
    T_y_s: 0.0002
    feedforward: feedforward
    drives: [dT_q_s]
    controller: none             # feedforward only
  d_axis:
    kind: feedback
    plant: stage
    T_y_s: 0.0002
    feedforward: feedforward     # it gives no u_o on d: u_d = 0 (no d current wanted)
    drives: [dT_d_s]
    controller: none
