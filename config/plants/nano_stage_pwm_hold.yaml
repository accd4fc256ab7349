description: >
  nano_stage_pwm with a truth that is 000 eq. (5.3)-(5.4) itself: each switching time a pulse of
  +-V_dc centred in the carrier period, to first order in its width (the model the multirate PWM
  feedforward is designed on), ideal sensors. On it the proposed method tracks exactly at frames.
base: nano_stage_pwm
truth:
  inverter:
    hold: pwm
