"""Benchmark: fit 8 cylinder parameters from 10 s of 1 kHz data (the issue's bound: 2 minutes).

    python benchmarks/bench_fit.py [--workers N] [--duration S]

A rig that differs from scenes/rig_id.yaml in every key (valve flow +20 %, spool bandwidth
-15 % and damping +15 %, bulk modulus x0.4, Coulomb x1.3, static x1.5, Stribeck velocity x1.5,
viscous x0.7) runs its own PI loop under the multisine; its record, with the sensors' noise, is
fitted from the scene's values with the valve command replayed. Printed: the progress, each
estimate's error and interval, the fit's wall time, and beside it one rollout's time measured in
the same run, so that the ratio (rollouts' worth of wall time) reads the same on a loaded machine.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from famsim.config.paths import scene_path
from famsim.config.scene import load_scene, with_overrides
from famsim.fit import replay as rp, solve
from famsim.fit.keys import parse_keys
from famsim.measurements import Measured

KEYS = ("valve.c_v,valve.bandwidth_hz,valve.damping,cylinder.bulk_modulus,friction.coulomb,friction.static,"
        "friction.stribeck_velocity,friction.viscous")
FACTORS = (1.2, 0.85, 1.15, 0.4, 1.3, 1.5, 1.5, 0.7)
NOISE = {"x_act": 5e-6, "P_A": 3e3, "P_B": 3e3}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    base = with_overrides(load_scene(scene_path("rig_id.yaml")).cases[0], sim={"duration": args.duration})
    keys = parse_keys([KEYS], base)
    start = np.array([k.value(base) for k in keys])
    truth = start * np.array(FACTORS)
    rig = with_overrides(rp.with_values(base, keys, truth), sensors={"load_cell_noise": 0.5, "seed": 1})
    sim = rp.simulate(rig)
    rng = np.random.default_rng(1)
    outputs = ("x_act", "F_cell", "P_A", "P_B")
    sig = {s: sim[s] + rng.normal(0.0, NOISE.get(s, 0.0), len(sim["t"])) for s in outputs}
    sig.update(u_cmd=sim["u_cmd"], P_fam=sim["P_fam"])
    meas = Measured("bench", sim["t"], sig, "replay", outputs)
    with tempfile.TemporaryDirectory() as tmp:
        tg = rp.Target.of(base, meas, Path(tmp), "bench")
        t0 = time.perf_counter()
        rp.residual([tg], keys, start)
        one = time.perf_counter() - t0
        with rp.Rollouts([tg], keys, args.workers) as ev:
            print(f"{len(keys)} keys, {len(sim['t'])} samples x {len(outputs)} signals, {ev.workers} workers; "
                  f"one rollout {one:.2f} s", flush=True)
            res = solve.least_squares(ev, [k.name for k in keys], start, [k.lo for k in keys],
                                      [k.hi for k in keys], progress=lambda s: print(s, flush=True))
    print(f"\n{'key':28} {'truth':>11} {'estimate':>11} {'error':>8}  95 % interval covers  identified")
    for i, k in enumerate(keys):
        lo, hi = res.ci95[i]
        print(f"{k.name:28} {truth[i]:11.5g} {res.value[i]:11.5g} {100 * (res.value[i] / truth[i] - 1):+7.3f} %"
              f"  {'yes' if lo <= truth[i] <= hi else 'no':>20}  {res.unidentified.get(k.name, 'yes')}")
    print(f"\nfit: {res.wall_s:.1f} s wall ({res.wall_s / one:.0f} rollouts' worth; {res.evaluations} rollouts, "
          f"{res.iterations} iterations, {res.status}); bound 120 s: {'met' if res.wall_s <= 120 else 'NOT met'}")


if __name__ == "__main__":
    main()
