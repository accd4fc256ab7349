kind: lssco
description: >
  Long-sampling short-cycle observer (LSSCO) of 000 Ch. 7 on the Table 7.1 stage: moving
  differences (000 eq. (7.1)-(7.5)), the singlerate minimum-order (eq. (7.15), N = 1) and
  full-order (eq. (7.13), N = 1) observers and the LSSCO based on the minimum-order observer
  with the moving update (eq. (7.11)-(7.16)) and the dead-time extension (eq. (7.17)-(7.19)),
  compared by the 3 sigma of their velocity and disturbance errors (000 Table 7.2) and in the
  500 Hz sinusoidal sensor-noise case of 000 Fig. 7.9.
plant: lssco_stage                 # config/plants/lssco_stage.yaml: 000 Table 7.1 (input dead time 1 T_u, 0.1 um)
T_u_s: 1/2000                      # 000 Table 7.1: sampling period
output_dead_time_s: 1/2000         # 000 Table 7.1: T_do = T_u (the plant block has no output delay)
N: 4                               # 000 Sec. 7.5.2-7.5.3: long sampling N T_u
simulation:                        # 000 Sec. 7.5.1
  duration_s: 2.0                  # chosen (not printed): two periods of the 1 Hz input
  evaluate_from_s: 0.5             # chosen: 3 sigma over 0.5 .. 2 s, after the observers' start-up transient
  input_amplitude_N: 0.025         # 000 Sec. 7.5.1: sinusoidal u(t), amplitude 0.025
  input_frequency_hz: 1.0          # 000 Sec. 7.5.1: 1 Hz
  disturbance_N: 0.05              # 000 Sec. 7.5.1: step d(t) = 0.05 from t = 0, entering as b_cp (u - d) (eq. 7.6)
observers:
  # The poles are not printed. Chosen so that the singlerate minimum-order observer reproduces the
  # first row of 000 Table 7.2 in this simulation (a fast velocity pole and a slow disturbance
  # pole; a double pole cannot give both 10.5e-5 m/s and 14.1 mN), and the full-order observer's
  # extra (LPF) pole so that its velocity 3 sigma is the text's 9.62e-5 m/s. The LSSCO has no free
  # parameter left: it is the minimum-order observer of the N-sample model with the same
  # continuous poles, scaled like the full-order ones to the same low-frequency sensitivity
  # (000 Sec. 7.5.3, Fig. 7.7).
  minimum_order_poles_hz: [223.0, 1.5]
  full_order_extra_pole_hz: 830.0
moving_difference_N: [1, 4]        # 000 eq. (7.1) and (7.4), Fig. 7.4-7.5
noise_case:                        # 000 Sec. 7.5.3, Fig. 7.9: sinusoidal sensor noise
  amplitude_m: 1.0e-7              # 100 nm
  frequency_hz: 500.0              # = 1/(N T_u): folds to DC in the N T_u observer
frequency_response:                # 000 Fig. 7.4, 7.6, 7.7
  f_min_hz: 0.1
  f_max_hz: 1000.0
  points: 300
text_table_7_2:                    # 000 Table 7.2 (simulation): 3 sigma of the errors as printed
  singlerate_minimum_order: {velocity_m_s: 10.5e-5, disturbance_N: 14.1e-3}
  singlerate_full_order: {velocity_m_s: 9.62e-5, disturbance_N: 12.6e-3}
  lssco: {velocity_m_s: 8.58e-5, disturbance_N: 11.0e-3}
