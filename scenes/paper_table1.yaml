name: paper_table1
description: >-
  Seed paper Table 1 (simulation study, Sec. 3, Fig. 4-6): the FAM of Table 1 pressurized by a
  step to 206.84 kPa (30 psi) at t = 0 against emulated mass-spring-dampers, PI position loop.
defaults:
  sim: {duration: 3.0}
  pressure: {type: step, value: 206840.0, t0: 0.0}
  controller: {type: pi, kp: 6000.0, ki: 30000.0, rate_hz: 1000.0}
cases:
  - {name: m5_z5, load: {m: 5.0, k: 125.0, zeta: 5.0}}
  - {name: m5_z2, load: {m: 5.0, k: 125.0, zeta: 2.0}}
  - {name: m5_z1, load: {m: 5.0, k: 125.0, zeta: 1.0}}
  - {name: m6_z5, load: {m: 6.0, k: 150.0, zeta: 5.0}}
  - {name: m6_z2, load: {m: 6.0, k: 150.0, zeta: 2.0}}
  - {name: m6_z1, load: {m: 6.0, k: 150.0, zeta: 1.0}}
  - {name: m7_z5, load: {m: 7.0, k: 175.0, zeta: 5.0}}
  - {name: m7_z2, load: {m: 7.0, k: 175.0, zeta: 2.0}}
  - {name: m7_z1, load: {m: 7.0, k: 175.0, zeta: 1.0}}
