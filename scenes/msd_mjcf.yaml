name: msd_mjcf
description: >-
  The paper's mass-spring-damper as an MJCF load (m 5, k 125, zeta 1), to check it against the analytic one.
  Step and 1 Hz sine FAM pressure inputs, with pi_ff and the paper's pi.
defaults:
  sim: {duration: 3.0}
  load: {type: mjcf, file: ../mjcf/loads/msd.xml, origin: fam_origin, insertion: fam_insertion}
  controller: {type: pi_ff}
cases:
  - {name: step_pi_ff}
  - {name: sine_pi_ff, pressure: {type: sine, value: 206840.0, amplitude: 50000.0, frequency_hz: 1.0}}
  - {name: step_pi, controller: {type: pi}}
  - {name: sine_pi, controller: {type: pi}, pressure: {type: sine, value: 206840.0, amplitude: 50000.0, frequency_hz: 1.0}}
