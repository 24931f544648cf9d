name: table3_fit_fitted
description: 'Seed Table 3 fitted: the paper''s experiment (Fig. 7 FAM, thick-walled, pneumatic to 206.84
  kPa; the Table 2 loads, zeta = 25 / 20 / 15, k = 25 m) under a slow, purely proportional position loop,
  whose gain, the FAM''s bladder modulus (its stiffness) and the sonic conductance of the FAM''s pneumatic
  valve (how fast the pressure step fills it) examples/study_table3_fit.py identifies from the six damped
  frequencies of Table 3 and the zeta = 25 responses barely ringing (overshoot at most 5 %). The values
  here are the start; the fitted ones are in table3_fitted.yaml. Sensor noise is off: the paper reports
  no spread, and a fit''s rollouts must be repeatable. Fitted by famsim fit: controller.kp = 113.685,
  fam.bladder_modulus = 119998, bundle.sonic_conductance = 5.20883e-10.'
defaults:
  sim:
    duration: 3.0
  fam:
    model: thick_wall
    L0: 0.127
    r0: 0.0127
    r_inner: 0.0064
    theta0_deg: 29.67
    bladder_modulus: 119997.94967557957
  bundle:
    mu_fams:
    - 1
    mu_pressure: pneumatic
    sonic_conductance: 5.208828261342718e-10
  pressure:
    type: step
    value: 206840.0
    t0: 0.0
  controller:
    type: pi
    kp: 113.68509854937726
    ki: 0.0
    rate_hz: 1000.0
cases:
- name: m5_z25
  load:
    m: 5.0
    k: 125.0
    zeta: 25.0
- name: m5_z20
  load:
    m: 5.0
    k: 125.0
    zeta: 20.0
- name: m5_z15
  load:
    m: 5.0
    k: 125.0
    zeta: 15.0
- name: m6_z25
  load:
    m: 6.0
    k: 150.0
    zeta: 25.0
- name: m6_z20
  load:
    m: 6.0
    k: 150.0
    zeta: 20.0
- name: m6_z15
  load:
    m: 6.0
    k: 150.0
    zeta: 15.0
- name: m7_z25
  load:
    m: 7.0
    k: 175.0
    zeta: 25.0
- name: m7_z20
  load:
    m: 7.0
    k: 175.0
    zeta: 20.0
- name: m7_z15
  load:
    m: 7.0
    k: 175.0
    zeta: 15.0
