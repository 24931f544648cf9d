"""Wall time of sweeps on this machine's cores, the thread batch against the process pool.

1. Table 1 as a sweep (9 runs) from the CLI, as a user runs it.
2. 1008 full-order Table-1-like runs of 3 s (9 cases x Kp x Ki, 14 x 8), summaries included, on
   2 workers, taken in turn: the process pool of `famsim sweep` before the batch path
   (`famsim.apps.sweep._local`, one fresh Simulation per run), the thread batch it now takes
   (`famsim.sim.batch`: simulations kept per thread, desired twins shared), and the same grid with
   the fast cylinder at one step per 1 ms tick. Issue 11's target: <= 60 s for the full-order
   batch on 2 cores. The two full-order sets of summaries are compared (wall times aside).

    python benchmarks/bench_sweep.py [--runs-only]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from famsim.apps.sweep import _entry, _local, run_id
from famsim.config.paths import scene_path
from famsim.config.scene import load_scene, with_overrides
from famsim.sim import batch

KP = np.linspace(3000.0, 16000.0, 14)
KI = np.linspace(0.0, 50000.0, 8)
WORKERS = 2


def grid(model: str = "full") -> list:
    extra = {"cylinder": {"model": "fast"}, "sim": {"timestep": 1e-3}} if model == "fast" else {}
    return [with_overrides(c, controller={"kp": float(kp), "ki": float(ki)}, **extra)
            for c in load_scene(scene_path("paper_table1.yaml")).cases for kp in KP for ki in KI]


def _timed(fn):
    t0, c0 = time.perf_counter(), os.times()
    out = fn()
    c1 = os.times()
    cpu = (c1.user - c0.user) + (c1.system - c0.system) + (c1.children_user - c0.children_user) \
        + (c1.children_system - c0.children_system)
    return out, time.perf_counter() - t0, cpu


def _strip(entries) -> str:
    clock = ("wall_s", "wall_desired_s")
    return json.dumps([{k: v for k, v in e.items() if k not in clock} for e in entries], sort_keys=True)


def main() -> None:
    os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:WORKERS]))
    if "--runs-only" not in sys.argv:
        scene = str(scene_path("paper_table1.yaml"))
        walls = []
        for _ in range(3):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "famsim", "sweep", scene, "--set", "controller.type=pi",
                                "--out", tmp + "/sw"], check=True, capture_output=True)
                walls.append(time.perf_counter() - t0)
        print(f"Table 1 as a sweep (9 runs x 3 s, {WORKERS} cores), whole command: "
              f"{min(walls):.2f} s wall (best of 3; {', '.join(f'{w:.2f}' for w in walls)})")
    full, fast = grid("full"), grid("fast")
    batch.run_many(full[:2] + fast[:2], WORKERS, _entry)  # warm the numba caches in this process
    print(f"\n{len(full)} Table-1-like runs of 3 s (9 cases x {len(KP)} Kp x {len(KI)} Ki), summaries, "
          f"{WORKERS} workers on {WORKERS} cores; CPU = user + system of the process and its workers")
    print(f"{'':<44} {'wall (s)':>9} {'CPU (s)':>8} {'runs/s':>7}")
    rows = {}

    def show(name, fn):
        out, wall, cpu = _timed(fn)
        rows[name] = (out, wall)
        print(f"{name:<44} {wall:>9.1f} {cpu:>8.1f} {len(full) / wall:>7.1f}", flush=True)

    show("full order, process pool (before)", lambda: {run_id(c): e for c, e in _local(full, WORKERS)})
    show("full order, thread batch (famsim sweep now)",
         lambda: dict(zip(map(run_id, full), batch.run_many(full, WORKERS, _entry), strict=True)))
    show("fast model (1 ms step), thread batch", lambda: batch.run_many(fast, WORKERS, _entry))
    (pool, t_pool), (threads, t_threads), (_, t_fast) = rows.values()
    same = all(_strip([pool[k]]) == _strip([threads[k]]) for k in pool) and pool.keys() == threads.keys()
    print(f"thread batch / process pool speed: {t_pool / t_threads:.2f}x; fast / full (thread batch): "
          f"{t_threads / t_fast:.2f}x; full-order summaries identical: {same}")

if __name__ == "__main__":
    main()
