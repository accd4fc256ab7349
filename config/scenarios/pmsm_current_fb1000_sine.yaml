description: >
  000 Sec. 6.3.3 (Fig. 6.3): the q-axis current loop of the PMSM drive (Table 6.1, the shaft turning freely), the 1 kHz current feedback alone at a 10 kHz carrier (the text's high-bandwidth cascade).
  Current PI of eq. (6.2) with the back-EMF decoupling K_e w of Sec. 6.3.1 and a computation delay of one sample
  (chosen and stated: the voltage computed at sample k is applied at k + 1; the feedforward, known ahead, is not
  delayed). The three current scenarios of each reference are the text's three plots.
periods:
  T_u_s: 0.0001                  # 000 Sec. 6.3.3: the 10 kHz carrier, one control period per carrier period
duration_s: 0.06                 # five periods and 10 ms after them
plants:
  drive: {plant: pmsm_drive_current, truth: modelled}
blocks:
  trajectory:
    kind: trajectory
    plant: drive
    T_r_s: 0.0001
    # 000 Sec. 6.3.3: a 100 Hz sine; 0.5 A amplitude chosen (the text prints none): about 41 V on Table 6.1's 130 mH
    tolerance: {i_q_A: 0.01}     # chosen: 10 mA
    profile: {kind: sine, axis: i_q_A, amplitude: 0.5, frequency_hz: 100.0, cycles: 5}
  reference:
    kind: feedforward
    plant: drive
    T_r_s: 0.0001
    reference: trajectory
    method: none               # no feedforward: the reference is the current loop's target
  current_loop:
    kind: feedback
    plant: drive
    T_y_s: 0.0001
    feedforward: reference
    controller: pmsm_cascade     # without speed_bandwidth_hz: the current loop alone
    current_bandwidth_hz: 1000.0   # 000 Sec. 6.3.3
    decoupling: true             # Sec. 6.3.3: "the decoupling control ... is employed in both"
    computation_delay_samples: 1
