kind: self_resonance_cancellation
description: >
  Self resonance cancellation generalized to the motor/load two-inertia system (000 Sec. 8.7,
  eq. (8.25)-(8.42), Table 8.3): SISO PID x notch (5 Hz) against SIMO SRC (20 Hz), Table 8.4.
plant:
  model: motor_load_two_inertia  # 000 eq. (8.25)-(8.26), no damping
  parameters:                    # 000 Table 8.3
    J_M_kg_m2: 0.02
    J_L_kg_m2: 0.01
    K_N_m_per_rad: 1000.0
  dead_time_s: 0.0               # 000 Sec. 8.7 has no dead time
sample_period_s: 0.0002          # 000 Sec. 8.7.3: 200 us, Tustin
siso:
  output: theta_L
  bandwidth_hz: 5.0              # 000 Sec. 8.7.3
  notch_zeta: 1.0                # chosen (not printed): reproduces Table 8.4 SISO 12.2 dB / 30.2 deg;
  notch_depth: 0.0               #   depth 0 puts the notch zeros on the undamped resonance (61.6 Hz)
simo:
  output: theta_L
  auxiliary_output: theta_M
  bandwidth_hz: 20.0             # 000 Sec. 8.7.3
  # Sec. 8.7.3 names a 1 Hz HPF, but Table 8.4 (GM Inf, PM 43.5 deg) is the loop without it: with
  # the HPF the cancellation of the *undamped* resonance is no longer exact and the loop has a pole
  # on the imaginary axis at 61.6 Hz. The loop with the 1 Hz HPF is reported as "simo_hpf".
  hpf_hz: null
  compare_hpf_hz: 1.0
cases:
  nominal: {}
reference:                       # 000 Table 8.4
  table: "000 Table 8.4"
  nominal: {siso: {gain_margin_db: 12.2, phase_margin_deg: 30.2}, simo: {gain_margin_db: .inf, phase_margin_deg: 43.5}}
simulations: []
