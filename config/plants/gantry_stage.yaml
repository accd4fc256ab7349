description: >
  Gantry stage, one axis (000 Sec. 2.4.2, Fig. 2.6, eq. (2.7)-(2.8)): carriage and
  table coupled by a rotational spring; the same structure as the Nano-stage of
  Ch. 8 (Fig. 8.2). Output X2 is the table position.
model: two_inertia_stage
nominal:
  # Not printed (seeds/README "known gaps"). Chosen for a large stage with the primary
  # resonance at 17 Hz (000 Sec. 2.4.2: "about 17 Hz"; damping ratio 0.016) and a P-PI
  # feedback bandwidth of about 3 Hz (Sec. 2.5.1, Fig. 2.9(b); gains in the scenarios).
  M_kg: 60.0                     # chosen: carriage mass
  m_kg: 40.0                     # chosen: table mass
  J_kg_m2: 0.5                   # chosen: table inertia about its centre of gravity
  C_N_s_per_m: 150.0             # chosen: carriage viscosity (air guide + motor)
  k_theta_N_m_per_rad: 30470.0   # chosen: rotational stiffness -> resonance 17.0 Hz
  mu_theta_N_m_s_per_rad: 8.0    # chosen: rotational damping -> zeta ~0.01
  L_m: 0.30                      # chosen: pivot to table centre of gravity (the tilt under
                                 # acceleration is what a rigid-body feedforward misses)
  l_m: 0.16                      # chosen: pivot to the table encoder
truth:
  parameters:
    # Modelling error of the resonance mode (the text's "modelling error"), not of the
    # rigid-body terms, which its P-PI feedback with integral action absorbs in either method.
    k_theta_N_m_per_rad: 27423.0 # -10 % stiffness: resonance moves to ~16.2 Hz
    mu_theta_N_m_s_per_rad: 9.0  # +12 % damping
    m_kg: 40.02                  # +0.05 % table mass
  output_quantization:
    X2: 5.0e-10                  # encoder count [m]; s_range = +-1000 counts = +-0.5 um (Table 2.2)
velocity_outputs:
  X2: V2
travel_limits:
  X2: [-0.05, 1.5]               # [m]
motion_limits:                   # chosen: the Table 2.2 scan needs 0.6 m/s and 1.6 m/s^2
  X2: {velocity: 1.0, acceleration: 5.0}          # [m/s], [m/s^2]
