name: paper_table2
description: >-
  Seed paper Table 2 (proof-of-concept experiment, Sec. 4, Fig. 8-10, Table 3): the same masses
  and springs with the heavier damping ratios the experiment needed, zeta = 25, 20, 15. The
  simulated FAM is the Table 1 model, not the experiment's FAM (the paper says so too).
defaults:
  sim: {duration: 3.0}
  pressure: {type: step, value: 206840.0, t0: 0.0}
  controller: {type: pi, kp: 6000.0, ki: 30000.0, rate_hz: 1000.0}
cases:
  - {name: m5_z25, load: {m: 5.0, k: 125.0, zeta: 25.0}}
  - {name: m5_z20, load: {m: 5.0, k: 125.0, zeta: 20.0}}
  - {name: m5_z15, load: {m: 5.0, k: 125.0, zeta: 15.0}}
  - {name: m6_z25, load: {m: 6.0, k: 150.0, zeta: 25.0}}
  - {name: m6_z20, load: {m: 6.0, k: 150.0, zeta: 20.0}}
  - {name: m6_z15, load: {m: 6.0, k: 150.0, zeta: 15.0}}
  - {name: m7_z25, load: {m: 7.0, k: 175.0, zeta: 25.0}}
  - {name: m7_z20, load: {m: 7.0, k: 175.0, zeta: 20.0}}
  - {name: m7_z15, load: {m: 7.0, k: 175.0, zeta: 15.0}}
