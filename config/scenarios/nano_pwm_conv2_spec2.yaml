description: >
  000 Sec. 5.6, Spec. 2, "Conventional 2" (eq. (5.6)): 1 um in t_d = 2 ms.
periods:
  T_u_s: 0.0002                  # 000 Sec. 5.2: the carrier period; T_y = T_u
duration_s: 0.012
plants:
  stage: {plant: nano_stage_pwm, truth: modelled}
blocks:
  trajectory:
    kind: trajectory
    plant: stage
    T_r_s: 0.0006                # n = 3: the order of eq. (5.6)
    profile: {kind: point_to_point, axis: y, start: 0.0, end: 1.0e-6, duration_s: 0.002, order: 5}
    # 000 Sec. 5.6: a 5th-order move; A_ref = 1 um chosen (Table 5.4 is not in the text)
    tolerance: {y: 1.0e-7}       # 000 Sec. 5.6: the 100 nm position error tolerance
  feedforward:
    kind: feedforward
    plant: stage
    T_r_s: 0.0006
    reference: trajectory
    method: current_reference_ptc  # 000 Sec. 5.4.2: PTC on the ZOH model from the current reference
    current_loop_hz: 1000.0      # "Conventional 2": the ideal first-order current loop, tau = 1/(2 pi 1000)
  q_axis:
    kind: feedback
    plant: stage
    T_y_s: 0.0002
    feedforward: feedforward
    drives: [dT_q_s]
    controller: position_current  # 000 Fig. 5.6: PID position loop around the PI current loop, on the errors
    output: y
    current_output: i_q
    position_bandwidth_hz: 100.0  # 000 Sec. 5.4.5: "band frequency of the position loop was 100 Hz"
    current_bandwidth_hz: 1000.0  # 000 Sec. 5.3.2: the current loop a first-order 1 kHz system
  d_axis:
    kind: feedback
    plant: stage
    T_y_s: 0.0002
    feedforward: feedforward     # no u_o on d, nominal i_d = 0
    drives: [dT_d_s]
    controller: position_current  # the current loop alone: i_d held at 0
    current_output: i_d
    current_bandwidth_hz: 1000.0
