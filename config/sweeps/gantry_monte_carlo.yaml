description: >
  The gantry scan of 000 Sec. 2.8 (Table 2.2) with the truth model's rotational stiffness, its
  damping and the table mass drawn uniformly within +-10 % of the plant file's truth values,
  200 draws, the same draws for the conventional feedforward and the multirate VSPTC. Figures:
  the settling time into s_range = +-1000 counts (null: not settled within the 1.8 s run) and the
  max error of X2.
run: [gantry_conventional, gantry_multirate_vsptc]
labels: {gantry_conventional: conventional, gantry_multirate_vsptc: multirate VSPTC}
samples: 200
seed: 2026
axes:
  - key: plant.truth.parameters.k_theta_N_m_per_rad
    name: k_theta_N_m_per_rad
    distribution: uniform
    low: 0.9
    high: 1.1
    relative_to: plant.truth.parameters.k_theta_N_m_per_rad
  - key: plant.truth.parameters.mu_theta_N_m_s_per_rad
    name: mu_theta_N_m_s_per_rad
    distribution: uniform
    low: 0.9
    high: 1.1
    relative_to: plant.truth.parameters.mu_theta_N_m_s_per_rad
  - key: plant.truth.parameters.m_kg
    name: m_kg
    distribution: uniform
    low: 0.9
    high: 1.1
    relative_to: plant.truth.parameters.m_kg
figures:
  settling_time_s: metrics.X2.settling_time
  max_error_m: metrics.X2.max_error
