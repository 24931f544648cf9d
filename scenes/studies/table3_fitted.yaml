name: table3_fit_fitted
description: 'Seed Table 3 fitted: the paper''s experiment (the Fig. 7 FAM''s length and braid angle under
  the paper''s own FAM model, eq. 13-15, pressurized to 206.84 kPa; the Table 2 loads, zeta = 25 / 20
  / 15, k = 25 m) under a slow, purely proportional position loop, whose gain and the FAM''s blocked-force
  fit (eq. 15''s slope f_fit[0]: with the free-strain fit held, the FAM''s stiffness scales with it) examples/study_table3_fit.py
  identifies from the six damped frequencies of Table 3 and the zeta = 25 responses barely ringing (overshoot
  at most 5 %). The values here are the start (the blocked-force fit is the Table 1 FAM''s, Meller et
  al.''s latex FAM); the study writes the fitted ones into table3_fitted.yaml. Sensor noise is off: the
  paper reports no spread, and a fit''s rollouts must be repeatable. Fitted by famsim fit: controller.kp
  = 355.023, fam.f_fit[0] = 0.000727835.'
defaults:
  sim:
    duration: 3.0
  fam:
    model: kappa
    L0: 0.127
    r0: 0.0127
    theta0_deg: 29.67
    f_fit:
    - 0.0007278351496602134
    - -3.479
  pressure:
    type: step
    value: 206840.0
    t0: 0.0
  controller:
    type: pi
    kp: 355.02294814522287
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
