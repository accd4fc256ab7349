description: >
  The x/theta_y fine stage of xthy_stage.yaml (002 Table 1) with the modelling error that 002 Sec. 4.3
  names for its experiment: "the modeling error of g_12 may worse the tracking error of x_m". g_12 =
  x_m / tau_y (002 eq. (21)), the path from the pitching torque to the measured translation; 002
  Sec. 4.1 fitted g_21 (eq. (22)) and says g_12 and g_21 "contain some gaps". In the truth model g_12
  is 10 % larger than the printed one (chosen: 002 gives no number), g_11, g_21 and g_22 exact
  (core.models.xthy_stage, g12_error). Everything else (the design model, limits) is xthy_stage's.
base: xthy_stage
truth:                           # the modelling error only: ideal sensors, no disturbance
  parameters:
    g12_error: 0.10              # chosen: the truth's g_12 is 1.10 times the model's
