description: >
  The controllers' axes of the Nano-stage II (000 Sec. 9.3.2): u_x split over the twin linear
  motors, u_z / u_theta_x / u_theta_y over the four VCMs by eq. (9.2); x the mean of the two x
  encoders, z / theta_x / theta_y from the four VCM encoders by eq. (9.3). The lever arms are the
  controllers' belief about the stage; they equal the plant file's spans (config/plants/nano_stage2.yaml).
transform: nano_stage2
parameters:
  L_xa_m: 0.20                   # chosen: VCM span in x (eq. (9.2))
  L_ya_m: 0.16                   # chosen: VCM span in y
  L_xs_m: 0.18                   # chosen: VCM encoder span in x (eq. (9.3))
  L_ys_m: 0.14                   # chosen: VCM encoder span in y
  x_split: [0.5, 0.5]            # chosen: equal currents in the twin motors (no yaw is modelled)
