"""Speed of the limb and recruitment scenes: real-time factor of a case, Python loop against the
compiled one, side by side.

For each case (its scene's own duration and step) this times, on one core, best of REPEATS taken
in turn (so that the ratios compare timings of the same moment on a shared machine), what a user
waits for: ``Simulation.run()`` from rest -- rig, emulated load, desired twin, task and
recruitment, recording -- through the Python tick loop (``compiled=False``) and through the
compiled one. Times are the thread's CPU time, which a machine shared with other work leaves
intact. JIT compiles are warmed up first and not counted. The Table 1 case m = 5, zeta = 1 is
the mass-spring-damper reference; a limb case steps three MuJoCo models a tick (rig, emulated
limb, twin) where it steps two, so its compiled case runs at about 2/3 of the reference's.

The floor is MuJoCo alone: ``mj_step`` of each model the case steps, as many steps as a run
takes (the rig and the twin ``substeps`` a tick, an emulated limb its own ``n``), in C
(``mj_step``'s ``nstep``) from the state half way through the run with its controls held, 50
ticks at a time, FAM callbacks installed. No loop over those models can pass it: the floor over
a case's RTF is the share of its time that is MuJoCo's own step. Targets (issue 11): limb scenes >= 40x, recruitment
scenes >= 25x.

The last columns run the case on the fast model (``cylinder.model: fast``) at the largest step
of 1 ms / 0.5 ms that the case allows (a bundle's MU valves need < 0.63 ms), with its NRMSE of the
piston position against the full-order run: the fast model is for screening and fitting.

    python benchmarks/bench_scenes.py
"""

from __future__ import annotations

import copy
import dataclasses
import os

import mujoco
import numpy as np

from famsim.config.paths import scene_path
from famsim.config.scene import CaseConfig, load_scene, with_overrides
from famsim.errors import FamsimError
from famsim.physics import callbacks
from famsim.sim.loads import MjcfLoad
from famsim.sim.simulation import Simulation
from machine import reference_s, timed  # benchmarks/machine.py

CASES = (
    ("paper_table1.yaml", "m5_z1"),
    ("arm_1dof.yaml", "step_pi_ff"),
    ("arm_1dof.yaml", "sine_pi"),
    ("arm_2dof.yaml", "step_pi_ff"),
    ("knee_seated.yaml", "sine_pi_ff"),
    ("mini_cheetah_knee.yaml", None),
    ("recruitment_arm.yaml", "all_sine"),
    ("recruitment_arm.yaml", "orderly_steps"),
)
REPEATS = 3


def scene_case(scene: str, name: str | None) -> CaseConfig:
    cases = load_scene(scene_path(scene)).cases
    return cases[0] if name is None else next(c for c in cases if c.name == name)


def timings(c: CaseConfig) -> tuple[list[float], bool]:
    """Best-of-REPEATS CPU times of the case's run on the Python and the compiled loop, and
    whether the compiled loop took the case."""
    py, cc = Simulation(c, compiled=False), Simulation(c)
    py.run(), cc.run()  # warm
    best = [float("inf")] * 2
    for _ in range(REPEATS):
        for i, t in enumerate((timed(py.run)[2], timed(cc.run)[2])):
            best[i] = min(best[i], t)
    return best, cc._compiled is not None


CHUNK = 50  # ticks stepped from the half-way state before it is taken again


def floor(c: CaseConfig) -> float:
    """Best-of-REPEATS CPU time of MuJoCo's own steps of the case's models over its duration (see
    the module's docstring), stepped CHUNK ticks at a time from the state half way through the run
    (held controls would carry a model far from its trajectory over a whole run)."""
    half = dataclasses.replace(c, sim=dataclasses.replace(c.sim, duration=c.sim.duration / 2))
    sim = Simulation(half)
    sim.run()
    chunks = round(c.sim.duration * c.controller.rate_hz / CHUNK)
    models = [(sim.rig_model, sim.rig, sim.substeps), (sim.direct_model, sim.direct, sim.substeps)]
    if isinstance(sim.load, MjcfLoad):
        models.append((sim.load.model, sim.load.data, sim.load.n))
    best = float("inf")
    with callbacks.installed():
        for _ in range(REPEATS):
            total = 0.0
            for m, d, n in models:
                for _ in range(chunks):
                    dd = copy.copy(d)
                    total += timed(lambda m=m, dd=dd, k=n * CHUNK: mujoco.mj_step(m, dd, k))[2]
            best = min(best, total)
    sim.close()
    return best


def fast(c: CaseConfig) -> tuple[float, float, float]:
    """(step, best-of-REPEATS CPU time, NRMSE of x_act against the full-order run) of the case
    on the fast model."""
    with Simulation(c) as sim:
        full = sim.run()["x_act"]
    for h in (1e-3, 5e-4):
        try:
            sim = Simulation(with_overrides(c, cylinder={"model": "fast"}, sim={"timestep": h}))
            break
        except FamsimError:  # past a stability limit of this case
            continue
    else:
        raise FamsimError(f"{c.name}: the fast model is stable at neither 1 ms nor 0.5 ms")
    with sim:
        x = sim.run()["x_act"]
        best = min(timed(sim.run)[2] for _ in range(REPEATS))
    return h, best, float(np.sqrt(np.mean((x - full) ** 2)) / np.ptp(full))


def main() -> None:
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    print(f"famsim scene benchmark, mujoco {mujoco.__version__}, one core, best of {REPEATS} taken in turn;\n"
          f"RTF = real-time factor of a case (simulated time / thread CPU time of Simulation.run());\n"
          f"c/py = the compiled loop's speed over the Python loop's; floor = MuJoCo's own steps of the\n"
          f"case's models (see the docstring), c/floor = the compiled case's share of it\n")
    timings(scene_case(*CASES[0]))  # the first timings of a process run slow: not counted
    print(f"reference loop (benchmarks/machine.py) {reference_s():.2f} s before the table")
    print(f"{'scene':<24} {'case':<14} {'T (s)':>5} {'h (s)':>7} {'python':>7} {'compiled':>8} {'c/py':>6} "
          f"{'floor':>6} {'c/floor':>7} {'fast h':>7} {'fast':>6} {'NRMSE':>6}")
    for scene, name in CASES:
        c = scene_case(scene, name)
        (py, cc), took = timings(c)
        bare = floor(c)
        h_fast, t_fast, nrmse = fast(c)
        T = c.sim.duration
        note = "" if took else "  (compiled loop does not take this case)"
        print(f"{scene.removesuffix('.yaml'):<24} {c.name:<14} {T:>5.1f} {c.sim.timestep:>7.1e} "
              f"{T / py:>7.1f} {T / cc:>8.1f} {py / cc:>5.2f}x {T / bare:>6.1f} {bare / cc:>6.2f}x "
              f"{h_fast:>7.0e} {T / t_fast:>6.1f} {100 * nrmse:>5.2f}%{note}")
    print(f"reference loop {reference_s():.2f} s after it")


if __name__ == "__main__":
    main()
