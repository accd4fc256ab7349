description: >
  Single-mass precision stage of 000 Ch. 7 (Table 7.1, eq. (7.20)) on which the long-sampling
  short-cycle observer is compared: mass M, viscosity B, force input (b_cp = [0, 1/M] in
  eq. (7.20), so the input is a force in N; the thrust coefficient K_t = 28.5 N/A of Table 7.1
  only converts it to a motor current and is not part of the model), one T_u = 1/2000 s input
  dead time (the truth model below) and one T_u output dead time (000 Sec. 7.5.1; the plant
  block has no output delay, so designs and observers that need it add it themselves), encoder
  resolution 0.1 um.
model: single_mass_stage
nominal:
  M_kg: 14.3                     # 000 Table 7.1: mass
  B_N_s_per_m: 22.8              # 000 Table 7.1: viscosity
truth:
  input_dead_time_s: 1/2000      # 000 Table 7.1: T_di = T_u
  output_quantization:
    X: 1.0e-7                    # 000 Table 7.1: resolution 0.1 um
velocity_outputs:
  X: V
travel_limits:
  X: [-0.1, 0.1]                 # [m] chosen
