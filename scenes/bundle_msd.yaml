name: bundle_msd
description: >-
  A bundle of three motor units of two FAMs each on the rig, all MUs following the pressure
  step together (the conventional, no-recruitment baseline), against a six-times-scaled
  Table 1 load (m = 30 kg, k = 750 N/m): instant MU pressure, then MUs fed by their own valves.
defaults:
  sim: {duration: 3.0}
  load: {m: 30.0, k: 750.0, zeta: 2.0}
  bundle: {mu_fams: [2, 2, 2]}
  controller: {type: pi_ff}
cases:
  - {name: instant}
  - {name: hydraulic, bundle: {mu_pressure: hydraulic}}
