kind: multirate_pwm
description: >
  000 Ch. 5: the design figures of multirate PWM position control on the Nano-stage (Sec. 5.4-5.5):
  G_vib's frequencies, the frame of each feedforward, the space-vector pulse check and the voltage the
  2 ms move asks against the inverter's linear range.
plant: nano_stage_pwm
current_loop_hz: 1000.0          # 000 Sec. 5.3.2: "Conventional 2"'s first-order current loop, tau = 1/(2 pi 1000)
scenario: nano_pwm_proposed_hold_ff   # the 1 um, 2 ms move (Spec. 2's t_d; A_ref chosen)
