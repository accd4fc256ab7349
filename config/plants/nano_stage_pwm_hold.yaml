description: >
  nano_stage_pwm with a truth that is 000 eq. (5.3)-(5.4) itself: the rigid q-axis plant of eq. (5.8)
  (no resonance: G_vib's zeros put on its poles, so y is the position), each switching time a pulse of
  +-V_dc centred in the carrier period to first order in its width (the model the multirate PWM
  feedforward is designed on), ideal sensors. On it the proposed method tracks exactly at frames.
base: nano_stage_pwm
truth:
  parameters:                    # G_vib = 1: numerator = denominator of eq. (5.12)
    vib_b2: 1.0
    vib_b1: 33.5
    vib_b0: 1.772e7
  inverter:
    hold: pwm
