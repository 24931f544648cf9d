name: rig_id
description: >-
  The dynamometer as a lab identifies it: the Table 1 rig (full-order cylinder, MOOG G761, seal
  friction), the FAM against a mass-spring-damper (m = 5 kg, k = 125 N/m, zeta = 5) under the
  plain PI loop, driven by a multisine FAM pressure (0.5-20 Hz, 60 kPa about 150 kPa). Its keys
  are the start of famsim fit; the recording's own FAM pressure and valve command drive it.
defaults:
  sim: {duration: 5.0}
  load: {m: 5.0, k: 125.0, zeta: 5.0}
  pressure: {type: multisine, value: 150000.0, amplitude: 60000.0, f1_hz: 0.5, f2_hz: 20.0, lead_in: 0.5}
  controller: {type: pi, kp: 6000.0, ki: 30000.0, rate_hz: 1000.0}
cases:
  - {name: rig}
