"""Wall time of the main job, ``famsim run`` (Table 1: 9 cases x 3 s, CSVs and figures), as a user
runs it, on all cores against one (``--workers 1``), taken in turn so that the ratio compares the
same moment of a shared machine; then where one process's time goes (imports, loading the
compiled callbacks from numba's cache, simulating, metrics, files, figures). The numba cache and
Python's bytecode cache are warmed first, as a user's second run finds them (a cold cache costs a
one-off compile, excluded as issue 11 says); PYTHONDONTWRITEBYTECODE, which some sandboxes set,
would make every run compile famsim's ~150 modules again (~0.17 s), so the runs here unset it.
A reference time (benchmarks/machine.py) is taken before and after each pair of runs: a shared
VM's speed drifts, so walls compare only at a like reference.

    python benchmarks/bench_main_job.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from famsim.config.paths import scene_path
from machine import reference_s  # benchmarks/machine.py

SCENE = str(scene_path("paper_table1.yaml"))


ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _run(out: str, workers: int | None) -> float:
    cmd = [sys.executable, "-m", "famsim", "run", SCENE, "--out", out]
    if workers:
        cmd += ["--workers", str(workers)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=ENV)
    return time.perf_counter() - t0


def _profile() -> dict[str, float]:
    """One process, one core's worth of the job, timed by stage."""
    code = r"""
import json, sys, time
t0 = time.perf_counter()
from famsim.apps import cli  # everything `famsim run` imports
from famsim.apps.plots import case_figure, overview_figure, overview_tile, trace
from famsim.config.scene import load_scene
from famsim.metrics.summary import case_summary, load_title
from famsim.physics import callbacks
from famsim.records import write_csv
from famsim.sim.simulation import Simulation
t = {"imports": time.perf_counter() - t0}
t0 = time.perf_counter(); callbacks.warm(); t["callbacks from cache"] = time.perf_counter() - t0
scene = load_scene(sys.argv[1])
for k in ("simulate", "metrics", "CSV", "case figures", "overview panels", "overview figure"):
    t[k] = 0.0
tiles = []
for case in scene.cases:
    t0 = time.perf_counter()
    with Simulation(case) as sim:
        rec = sim.run()
    t1 = time.perf_counter(); e = case_summary(case, rec); t2 = time.perf_counter()
    write_csv(rec, sys.argv[2] + "/c.csv"); t3 = time.perf_counter()
    tr = trace(rec, load_title(case), e["emulation"]["nrmse"])
    case_figure(rec, tr, sys.argv[2] + "/c.png"); t4 = time.perf_counter()
    tiles.append(overview_tile(tr)); t5 = time.perf_counter()
    t["simulate"] += t1 - t0; t["metrics"] += t2 - t1; t["CSV"] += t3 - t2; t["case figures"] += t4 - t3
    t["overview panels"] += t5 - t4
t0 = time.perf_counter(); overview_figure(tiles, scene.name, sys.argv[2] + "/o.png")
t["overview figure"] = time.perf_counter() - t0
print(json.dumps(t))
"""
    import json
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code, SCENE, tmp], check=True, capture_output=True, text=True,
                             env=ENV)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    cores = len(os.sched_getaffinity(0))
    with tempfile.TemporaryDirectory() as tmp:
        _run(str(Path(tmp) / "warm"), None)  # the numba disk cache
        rows = []  # (reference before, all cores, one worker, reference after)
        for i in range(args.repeats):
            rows.append((reference_s(), _run(str(Path(tmp) / f"a{i}"), None),
                         _run(str(Path(tmp) / f"s{i}"), 1), reference_s()))
    load = "/".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"famsim run scenes/paper_table1.yaml (9 cases x 3 s, CSV + figures), {cores} cores, "
          f"load average {load}, {args.repeats} repeats, each between two reference loops")
    print(f"  {'reference':>10} {'all cores':>10} {'one worker':>11} {'speed-up':>9}")
    for before, a, s, after in rows:
        print(f"  {before:8.2f} s {a:8.2f} s {s:9.2f} s {s / a:8.2f}x   (reference after {after:.2f} s)")
    best = min(rows, key=lambda r: r[1])
    print(f"  best: {best[1]:.2f} s on all cores, {min(r[2] for r in rows):.2f} s on one worker")
    prof = _profile()
    total = sum(prof.values())
    print(f"\nwhere one process's {total:.2f} s go (serial, stage by stage):")
    for k, v in prof.items():
        print(f"  {k:<22} {v:6.2f} s  {100 * v / total:5.1f} %")


if __name__ == "__main__":
    main()
