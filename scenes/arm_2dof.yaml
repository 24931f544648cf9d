name: arm_2dof
description: >-
  Shoulder (PD servo) + elbow, the FAM across the elbow (mjcf/loads/arm_2dof.xml).
  Step and 1 Hz sine FAM pressure inputs, with pi_ff and the paper's pi.
defaults:
  sim: {duration: 3.0}
  load: {type: mjcf, file: ../mjcf/loads/arm_2dof.xml, origin: fam_origin, insertion: fam_insertion}
  controller: {type: pi_ff}
cases:
  - {name: step_pi_ff}
  - {name: sine_pi_ff, pressure: {type: sine, value: 206840.0, amplitude: 50000.0, frequency_hz: 1.0}}
  - {name: step_pi, controller: {type: pi}}
  - {name: sine_pi, controller: {type: pi}, pressure: {type: sine, value: 206840.0, amplitude: 50000.0, frequency_hz: 1.0}}
