name: noise_filter
description: >-
  The seed paper's open question (Sec. 4): filtering load-cell noise adds delay to the loop.
  Load-cell noise RMS x low-pass cut-off x controller, on the Table 1 case m = 5 kg, zeta = 2.
defaults:
  sim: {duration: 3.0}
  load: {m: 5.0, k: 125.0, zeta: 2.0}
  sensors: {seed: 7}
cases:
  - {name: m5_z2}
sweep:
  sensors.load_cell_noise: [0.0, 0.5, 2.0, 5.0, 10.0]
  sensors.filter_hz: [null, 10.0, 20.0, 40.0, 80.0, 160.0]
  controller.type: [pi, pi_ff]
