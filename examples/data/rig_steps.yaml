# rig_steps.csv: the lab's column names and units (examples/make_fit_data.py)
file: rig_steps.csv
mode: replay
columns:
  t: {column: time, unit: "ms"}
  u_cmd: {column: valve_cmd, unit: "%"}
  P_fam: {column: fam_pressure, unit: "kPa"}
  x_act: {column: lvdt, unit: "mm"}
  F_cell: {column: load_cell, unit: "lbf"}
  P_A: {column: cap_pressure, unit: "psi"}
  P_B: {column: rod_pressure, unit: "psi"}
