name: recruitment_arm
description: >-
  Variable recruitment on the rig: a bundle of three motor units of two FAMs, each fed by its own
  valve (hydraulic), flexes the emulated 1-DOF arm (mjcf/loads/arm_1dof.xml) along an elbow-angle
  trajectory. (a) all MUs together vs. (b) orderly recruitment, smallest first, on the same task.
defaults:
  sim: {duration: 4.0}
  load: {type: mjcf, file: ../mjcf/loads/arm_1dof.xml, origin: fam_origin, insertion: fam_insertion}
  bundle: {mu_fams: [2, 2, 2], mu_pressure: hydraulic}
  task: {type: sine, joint: elbow, offset_deg: 10.0, amplitude_deg: 8.0, frequency_hz: 0.5}
  controller: {type: pi_ff}
cases:
  - {name: all_sine, bundle: {recruitment: all}}
  - {name: orderly_sine, bundle: {recruitment: orderly}}
  - {name: all_steps, bundle: {recruitment: all}, task: {type: steps}}
  - {name: orderly_steps, bundle: {recruitment: orderly}, task: {type: steps}}
