description: >
  Self resonance cancellation on the Nano-stage (000 Ch. 8) over the design model's rotational
  stiffness and table inertia: the SISO PID x notch against the SIMO design, each designed on a
  model whose k_theta and J are scaled (the reading of Table 8.2: "k_theta_n = 0.5 k_theta",
  "J_n = 5.0 J"; the real plant stays Table 8.1). Figures: stability, gain and phase margin of both
  loops broken at the plant input, continuous with the 0.6 ms dead time. The grid holds Table 8.2's
  two points: k x 0.5 (J x 1) and J x 5 (k x 1): SISO unstable, SIMO 17.8 dB / 35.7 deg.
design: src_nano_stage
fixed:                           # one case per point; no time simulations (000 Fig. 8.12-8.13) in a sweep
  cases: {sweep: {design_model: {k_theta_N_m_per_rad: 1.0, J_kg_m2: 1.0}}}
  real_plant_cases: {}
  reference: {}
  simulations: []
axes:
  - key: cases.sweep.design_model.k_theta_N_m_per_rad
    name: k_theta_scale
    linspace: [0.3, 1.5, 13]     # 0.3, 0.4, ..., 1.5: holds 0.5 and 1.0
  - key: cases.sweep.design_model.J_kg_m2
    name: J_scale
    linspace: [1.0, 6.5, 12]     # 1.0, 1.5, ..., 6.5: holds 1.0 and 5.0
figures:
  siso_stable: cases.sweep.siso.stable
  siso_gain_margin_db: cases.sweep.siso.gain_margin_db
  siso_phase_margin_deg: cases.sweep.siso.phase_margin_deg
  simo_stable: cases.sweep.simo.stable
  simo_gain_margin_db: cases.sweep.simo.gain_margin_db
  simo_phase_margin_deg: cases.sweep.simo.phase_margin_deg
stability: [siso_stable, simo_stable]
marks:                           # 000 Table 8.2's two robustness cases, and the nominal design
  - {label: "Table 8.2: k x 0.5", values: {k_theta_scale: 0.5, J_scale: 1.0}}
  - {label: "Table 8.2: J x 5", values: {k_theta_scale: 1.0, J_scale: 5.0}}
  - {label: nominal, values: {k_theta_scale: 1.0, J_scale: 1.0}}
