description: >
  The rigid Nano-stage of 000 Ch. 5 on its three-phase inverter (Sec. 5.3, Table 5.1, Fig. 5.5): the
  dq model of the linear motor, L di/dt = V - R i - K_e v, M v' = K_t i - B v, with the electrical
  angle held (micrometre moves), the primary resonance G_vib of eq. (5.12) on the measured position,
  and the switching times (Delta T_d, Delta T_q) of each carrier period as inputs (Sec. 5.4.4). The
  truth applies the space-vector pulses of each period (core.svm), each segment integrated exactly;
  nano_stage_pwm_hold.yaml is the same stage whose truth is the PWM-hold model eq. (5.3) itself.
model: nano_stage_pwm
nominal:
  L_H: 6.4e-3                    # 000 Table 5.1
  R_ohm: 13.1                    # 000 Table 5.1 (its unit is garbled in the text: Ohm)
  M_kg: 14.3                     # 000 Table 5.1
  B_N_s_per_m: 22.8              # 000 Table 5.1
  K_t_N_per_A: 28.5              # 000 Table 5.1
  K_e_V_s_per_m: 9.5             # 000 Table 5.1
  V_dc_V: 60.0                   # 000 Sec. 5.6: the inverter's input voltage
  carrier_period_s: 0.0002       # 000 Sec. 5.2: 2 ms is "10 times as long as the carrier period"
  vib_b2: 0.9429                 # 000 eq. (5.12): G_vib numerator s^2, s, 1
  vib_b1: 32.53
  vib_b0: 1.772e7
  vib_a1: 33.5                   # 000 eq. (5.12): denominator s, 1 (s^2: 1)
  vib_a0: 1.772e7
truth:
  inverter:
    hold: svm                    # 000 Sec. 5.4.4: the symmetric space-vector pulses of Tables 5.2-5.3
    electrical_angle_deg: 0.0    # chosen: the d axis on phase u (held: the moves are micrometres)
  output_quantization:
    y: 1.0e-9                    # 000 Sec. 5.3.1: linear encoders of 1 nm/pulse
travel_limits:
  y: [-0.001, 0.001]             # [m] (chosen: the moves of Sec. 5.6 are micrometres)
actuator_limits:                 # the carrier allows at most T_u per axis (the hexagon: T_u / sqrt(2) at any angle)
  dT_d_s: 0.0002
  dT_q_s: 0.0002
