name: mini_cheetah_knee
description: >-
  MIT Mini Cheetah's knee (mjcf/loads/mini_cheetah_knee.xml) driven by a FAM instead of its
  motor: a light, fast, lightly damped load dominated by the gearbox's reflected rotor inertia.
  Step and 1 Hz sine FAM pressure inputs, with pi_ff and the paper's pi.
defaults:
  sim: {duration: 3.0}
  load: {type: mjcf, file: ../mjcf/loads/mini_cheetah_knee.xml, origin: fam_origin, insertion: fam_insertion}
  controller: {type: pi_ff}
cases:
  - {name: step_pi_ff}
  - {name: sine_pi_ff, pressure: {type: sine, value: 206840.0, amplitude: 50000.0, frequency_hz: 1.0}}
  - {name: step_pi, controller: {type: pi}}
  - {name: sine_pi, controller: {type: pi}, pressure: {type: sine, value: 206840.0, amplitude: 50000.0, frequency_hz: 1.0}}
