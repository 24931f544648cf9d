name: table3
description: >-
  Seed Tables 2-3: damped natural frequency of desired and emulated responses vs. m_des, for the
  experiment's damping ratios (25, 20, 15) and the simulation's (2, 1), with the experiment's
  load-cell noise (0.5 N) and a 20 Hz filter, PI as in the paper.
defaults:
  sim: {duration: 3.0}
  sensors: {load_cell_noise: 0.5, filter_hz: 20.0, seed: 3}
cases:
  - {name: m5, load: {m: 5.0, k: 125.0}}
  - {name: m6, load: {m: 6.0, k: 150.0}}
  - {name: m7, load: {m: 7.0, k: 175.0}}
sweep:
  load.zeta: [25.0, 20.0, 15.0, 2.0, 1.0]
