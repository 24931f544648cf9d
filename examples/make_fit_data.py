"""The example recordings of ``famsim fit`` (examples/data/): a "lab's rig" that is the
scenes/rig_id.yaml twin with other cylinder parameters, recorded as a lab would record it.

    python examples/make_fit_data.py

The rig runs its own PI loop under a FAM pressure excitation; the recording keeps what a lab
measures, in a lab's units and names (ms, % of the valve's rated input, mm, lbf, psi, kPa),
with the sensors' noise: 0.5 N on the load cell (the scene's), 5 um on the LVDT, 3 kPa on each
chamber transducer, 0.5 kPa on the FAM's. ``rig_multisine`` (5 s, multisine) is fitted,
``rig_steps`` (4 s of pressure steps) is held out. The rig differs from the scene in TRUTH.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from famsim.config.dataspec import UNITS
from famsim.config.paths import scene_path
from famsim.config.scene import load_scene, with_overrides
from famsim.fit import replay

HERE = Path(__file__).resolve().parent / "data"
# The lab's rig: what the scene's estimates got wrong (valve flow +15 %, the oil column half as
# stiff, 30 % more Coulomb friction, 40 % less viscous).
TRUTH = {"valve": {"c_v": 5.61e-8 * 1.15}, "cylinder": {"bulk_modulus": 1.2e9 * 0.5},
         "friction": {"coulomb": 150.0 * 1.3, "viscous": 1000.0 * 0.6}}
NOISE = {"x_act": 5e-6, "P_A": 3e3, "P_B": 3e3, "P_fam": 500.0}
# famsim signal -> the lab's column and unit
LAB = {"t": ("time", "ms"), "u_cmd": ("valve_cmd", "%"), "P_fam": ("fam_pressure", "kPa"),
       "x_act": ("lvdt", "mm"), "F_cell": ("load_cell", "lbf"), "P_A": ("cap_pressure", "psi"),
       "P_B": ("rod_pressure", "psi")}
KIND = {"t": "time", "u_cmd": "voltage", "P_fam": "pressure", "x_act": "length", "F_cell": "force",
        "P_A": "pressure", "P_B": "pressure"}


def record(name: str, pressure: dict, duration: float, seed: int) -> None:
    case = load_scene(scene_path("rig_id.yaml")).cases[0]
    rig = with_overrides(case, **TRUTH, pressure=pressure, sim={"duration": duration},
                         sensors={"load_cell_noise": 0.5, "seed": seed})
    sim = replay.simulate(rig)
    rng = np.random.default_rng(seed)
    u_max = rig.valve.u_max
    cols, header = [], []
    for sig, (col, unit) in LAB.items():
        y = sim[sig] + (rng.normal(0.0, NOISE[sig], len(sim[sig])) if sig in NOISE else 0.0)
        factor = UNITS[KIND[sig]][unit] * (u_max if unit == "%" else 1.0)
        cols.append(y / factor)
        header.append(col)
    np.savetxt(HERE / f"{name}.csv", np.column_stack(cols), delimiter=",", header=",".join(header),
               comments="", fmt="%.7g")
    spec = [f"# {name}.csv: the lab's column names and units (examples/make_fit_data.py)",
            f"file: {name}.csv", "mode: replay", "columns:"]
    spec += [f"  {sig}: {{column: {col}, unit: \"{unit}\"}}" for sig, (col, unit) in LAB.items()]
    (HERE / f"{name}.yaml").write_text("\n".join(spec) + "\n")
    print(f"wrote {HERE / name}.csv ({len(sim['t'])} rows) and its spec {name}.yaml")


def main() -> None:
    HERE.mkdir(exist_ok=True)
    record("rig_multisine", {"type": "multisine", "seed": 0}, 5.0, 1)
    record("rig_steps", {"type": "steps", "f1_hz": 0.5, "f2_hz": 4.0, "amplitude": 50000.0, "seed": 3}, 4.0, 2)


if __name__ == "__main__":
    main()
