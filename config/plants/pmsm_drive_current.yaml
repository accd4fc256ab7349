description: >
  pmsm_drive with the q current tracked (000 Sec. 6.3: the current loop, the shaft turning freely): the
  trajectories plan i_q_A, the speed follows from the torque.
base: pmsm_drive
tracked_outputs: [i_q_A]
