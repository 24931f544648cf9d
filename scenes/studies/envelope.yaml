name: envelope
description: >-
  Emulation envelope: which (m, zeta, k) each controller emulates stably and within 5 % NRMSE.
defaults:
  sim: {duration: 2.0}
cases:
  - {name: env}
sweep:
  load.m: [1.0, 2.0, 3.0, 5.0, 8.0, 13.0, 20.0]
  load.zeta: [0.2, 0.5, 1.0, 2.0, 5.0]
  load.k: [125.0, 1000.0]
  controller.type: [pi, pi_ff]
