kind: self_resonance_cancellation
description: >
  Self resonance cancellation on the Nano-stage (000 Ch. 8): the SISO PID x notch of Sec. 8.4.1
  (5 Hz) against the SIMO design of Sec. 8.4.2 (20 Hz, 1 Hz HPF on the carriage), margins of
  each loop broken at the plant input (Table 8.2), continuous with the exact 0.6 ms dead time and
  sampled at 200 us (Tustin controllers, ZOH, dead time), and the tracking of Fig. 8.12-8.13.
plant:
  model: two_inertia_stage
  file: nano_stage               # config/plants/nano_stage.yaml: 000 Table 8.1 (parameters, T_d = 0.6 ms)
sample_period_s: 0.0002          # 000 Sec. 8.5: control period 200 us, Tustin controllers
siso:                            # 000 Sec. 8.4.1, eq. (8.3)-(8.6)
  output: X2
  bandwidth_hz: 5.0              # 000 Sec. 8.5
  notch_zeta: 0.5                # chosen (not printed): with notch_depth, reproduces Table 8.2 nominal
  notch_depth: 0.025             #   SISO 9.7 dB / 30.1 deg; notch at the primary resonance of the design model
simo:                            # 000 Sec. 8.4.2, eq. (8.19)-(8.24)
  output: X2
  auxiliary_output: X1
  bandwidth_hz: 20.0             # 000 Sec. 8.5
  hpf_hz: 1.0                    # 000 Sec. 8.5: HPF on C_X1
# 000 Table 8.2 as the text defines its rows: "k_theta_n = 0.5 k_theta", "J_n = 5.0 J" -- the
# *nominal* (design) value is off, the real plant is Table 8.1; the controllers designed from the
# nominal values are then fixed (the SISO notch lands on the resonance of the wrong model; the
# SIMO controller does not depend on k_theta or J, eq. (8.22), (8.24)).
cases:
  nominal: {}
  k_theta_half:
    design_model: {k_theta_N_m_per_rad: 0.5}
  inertia_x5:
    design_model: {J_kg_m2: 5.0}
# The other reading (issue 5: real k_theta = 0.5 x nominal, real J = 5 x nominal, controllers
# designed on Table 8.1): reported alongside under "real_plant_cases".
real_plant_cases:
  k_theta_half:
    real_plant: {k_theta_N_m_per_rad: 0.5}
  inertia_x5:
    real_plant: {J_kg_m2: 5.0}
reference:                       # 000 Table 8.2 (null = "Unstable")
  table: "000 Table 8.2"
  nominal: {siso: {gain_margin_db: 9.7, phase_margin_deg: 30.1}, simo: {gain_margin_db: 17.8, phase_margin_deg: 35.7}}
  k_theta_half: {siso: null, simo: {gain_margin_db: 17.8, phase_margin_deg: 35.7}}
  inertia_x5: {siso: null, simo: {gain_margin_db: 17.8, phase_margin_deg: 35.7}}
simulations:                     # 000 Fig. 8.12-8.13 through the offline engine
  - src_siso_fb
  - src_siso_vsptc_fb
  - src_simo_fb
  - src_simo_vsptc_fb
