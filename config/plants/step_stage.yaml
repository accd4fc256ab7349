description: >
  Step (XY) stage, X axis: ball-screw two-inertia system (000 Sec. 2.4.1, Fig. 2.3,
  eq. (2.5)-(2.6)). The model is built from the equations of motion in
  stage_cell.core.models.step_stage, which reproduce the printed coefficients.
  The feedback bandwidth: 000 Sec. 2.5.1 says the machine's tuned P-PI loop is "only about 3 Hz"
  (Fig. 2.9 (b)); the scenarios' chosen gains (kp_pos 30000) give 10.7 Hz (-3 dB of y_ref -> y,
  continuous, nominal plant), and they keep it. At 3 Hz (kp_pos 11000, nothing else changed) the
  multirate and single-rate VSPTC settle into 0.5 um in 140 and 149 ms on this truth model against
  36.8 and 42.0 ms: no order changes and neither comes nearer the text's 15 ms and > 200 ms, because
  what sets the settling here is the truth model's chosen parameter errors, which the text's
  "sufficiently adjusted" feedforward (Sec. 2.9) did not have; and 10.7 Hz meets the 150 ms spec of
  Sec. 2.6 with margin (test_feedforward.py::test_the_step_stages_p_pi_loop_is_11_hz...).
model: step_stage
nominal:
  M_px_kg: 266.0                 # 000 Sec. 2.4.1: mass of the moving part of the X axis
  SP_m_per_rev: 0.01             # 000 Sec. 2.4.1: ball-screw pitch
  # Not printed (seeds/README "known gaps"); chosen so that the primary resonance of
  # P_x/T and omega/T is at 70 Hz (Fig. 2.4: "about 70 Hz") with the anti-resonance of
  # omega/T at 50 Hz: K_n = M_px (2 pi 50)^2, J_ms = M_px BE (SP/2pi)^2 / ((70/50)^2 - 1).
  J_ms_kg_m2: 7.018e-4           # chosen: motor + screw inertia -> resonance 70.0 Hz
  C_ms_N_m_s_per_rad: 1.0e-3     # chosen: motor bearing viscosity (rigid-body pole ~0.1 Hz)
  K_n_N_per_m: 2.625e7           # chosen: nut/screw axial stiffness -> anti-resonance 50 Hz
  C_n_N_s_per_m: 6000.0          # chosen: nut damping -> resonance damping ratio ~0.05
  BE: 1.0                        # chosen: ideal transfer constant (reaction torque = SP/2pi * F)
truth:
  # The truth model for scenarios with `truth: modelled`: parameter errors, the
  # step-type friction of the ball screw (000 Sec. 2.5.5) and the linear-scale resolution.
  parameters:
    K_n_N_per_m: 2.3625e7        # -10 % stiffness: resonance moves to ~66 Hz
    C_n_N_s_per_m: 7200.0        # +20 % nut damping
    C_ms_N_m_s_per_rad: 2.0e-3   # twice the motor viscosity
    M_px_kg: 271.3               # +2 % moving mass (payload)
  input_disturbances:
    - {input: T_Nm, time_s: 0.0, value: -0.05}   # step-type friction torque [N m] (Sec. 2.5.5)
  output_quantization:
    P_x: 1.0e-9                  # linear scale resolution [m]
velocity_outputs:
  P_x: omega                     # the P-PI velocity loop closes on the motor speed (Sec. 2.5.1)
travel_limits:
  P_x: [-0.01, 0.31]             # [m]: a 300 mm stroke with 10 mm margins
motion_limits:                   # what the trajectory generator accepts for commanded moves (chosen)
  P_x: {velocity: 1.0, acceleration: 10.0}        # [m/s], [m/s^2]
