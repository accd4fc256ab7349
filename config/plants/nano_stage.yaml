description: >
  Nano-stage in the two-inertia mode (000 Sec. 8.3, Table 8.1, eq. (8.1)-(8.2)):
  carriage X1 and table X2 coupled by leaf springs, 0.6 ms dead time.
model: two_inertia_stage
nominal:
  M_kg: 7.7                      # 000 Table 8.1: carriage mass
  m_kg: 5.3                      # 000 Table 8.1: table mass
  J_kg_m2: 0.015                 # 000 Table 8.1: inertia
  C_N_s_per_m: 24.0              # 000 Table 8.1: viscosity
  k_theta_N_m_per_rad: 1700.0    # 000 Table 8.1: spring constant
  mu_theta_N_m_s_per_rad: 0.20   # 000 Table 8.1: decay constant
  L_m: 0.092                     # 000 Table 8.1: length L
  l_m: 0.085                     # 000 Table 8.1: length l
truth:
  input_dead_time_s: 6.0e-4      # 000 Table 8.1: dead time T_d (a whole number of T_u)
  output_quantization:
    X1: 1.0e-9                   # 000 Sec. 8.3.1: 1 nm/pulse linear encoders
    X2: 1.0e-9
velocity_outputs:
  X2: V2
travel_limits:
  X2: [-0.1, 0.1]                # [m]
motion_limits:                   # chosen
  X2: {velocity: 0.5, acceleration: 10.0}         # [m/s], [m/s^2]
