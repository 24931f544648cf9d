"""Speed of the emulation: real-time factor of each cylinder model at its converged step.

For each model option (full-order, reduced-order) this finds the largest physics step whose
halving changes x_act by < 0.1 % of its peak (Table 1 case m = 5, zeta = 1, controller pi, the
most sensitive one); the fast model runs at one step per 1 ms tick and is judged by its NRMSE
against the full model instead. Then it times on one core, best of several repeats taken in
turn (so that the ratios compare timings of the same moment on a shared machine):
  - emulation: the rig with the admittance controller and the recording, as `famsim run` times
    it (wall_s), through the Python tick loop and through the compiled one;
  - case: what a user waits for, rig + desired twin + recording (wall_s + wall_desired_s);
  - bare mj_step: the same rig model stepped along the same trajectory, in compiled code, by
    nothing but mj_step (the recorded pressure and valve command held over each tick): the
    floor any emulation loop on this model and step could reach;
(the whole `famsim run`, on all cores: bench_main_job.py). JIT compiles are warmed up first and
not counted. Targets (issue 11): compiled emulation >= 0.9x bare mj_step, a compiled case >= 40x
real time at h = 2e-4 s, the fast model >= 200x real time.

    python benchmarks/bench_run.py
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

import mujoco
import numpy as np
from numba import njit

from famsim.physics import callbacks
from famsim.config.scene import CaseConfig, ControllerConfig, CylinderConfig, LoadConfig, SimConfig
from famsim.errors import SceneError
from famsim.sim.simulation import Simulation
from machine import timed  # benchmarks/machine.py

STEPS = (3.0e-4, 2.0e-4, 1.0e-4, 5.0e-5)
REPEATS = 5


def case(model: str, h: float, ctl: str = "pi", duration: float = 3.0) -> CaseConfig:
    return CaseConfig(name="m5_z1", load=LoadConfig(m=5.0, k=125.0, zeta=1.0),
                      controller=ControllerConfig(type=ctl), cylinder=CylinderConfig(model=model),
                      sim=SimConfig(timestep=h, duration=duration))


def converged_step(model: str) -> tuple[float, float]:
    """Largest h in STEPS with |x(h) - x(h/2)| < 0.1 % of the peak; returns (h, that change)."""
    for h in STEPS:
        try:
            a = Simulation(case(model, h, duration=1.5)).run()["x_act"]
        except SceneError:
            continue  # past the stability limit
        b = Simulation(case(model, h / 2, duration=1.5)).run()["x_act"]
        change = float(np.max(np.abs(a - b)) / np.max(np.abs(b)))
        if change < 1e-3:
            return h, change
    raise RuntimeError(f"{model}: no converged step in {STEPS}")


FAST_STEP = 1e-3  # the fast model's point: one physics step per 1 ms control tick


def fast_step() -> tuple[float, float]:
    """The fast model at FAST_STEP, not searched: (h, the change when halving it). Its accuracy is
    judged against the full model (:func:`fast_nrmse`), not by its own convergence."""
    a = Simulation(case("fast", FAST_STEP, duration=1.5)).run()["x_act"]
    b = Simulation(case("fast", FAST_STEP / 2, duration=1.5)).run()["x_act"]
    return FAST_STEP, float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def fast_nrmse(ctl: str) -> float:
    """x_act NRMSE of the fast model at FAST_STEP against the full model at the default step."""
    full = Simulation(case("full", 2e-4, ctl)).run()["x_act"]
    fast = Simulation(case("fast", FAST_STEP, ctl)).run()["x_act"]
    return float(np.sqrt(np.mean((fast - full) ** 2)) / np.max(np.abs(full)))


_MJ_STEP = ctypes.CDLL(str(min(Path(mujoco.__file__).parent.glob("libmujoco.so*")))).mj_step
_MJ_STEP.argtypes, _MJ_STEP.restype = (ctypes.c_size_t, ctypes.c_size_t), None  # pointers as integers


@njit
def _replay(m, d, ctrl, fams, cylinder, pressure, u, substeps):
    for k in range(len(pressure) - 1):
        for a in fams:
            ctrl[a] = pressure[k]
        if cylinder >= 0:
            ctrl[cylinder] = u[k]
        for _ in range(substeps):
            _MJ_STEP(m, d)


def bare(sim: Simulation, rec, twin: bool) -> tuple[float, float]:
    """mj_step alone along the trajectory of ``rec`` (a run of ``sim``): the rig under the
    recorded pressure and valve command, or the twin under the pressure."""
    sim.reset()
    if twin:
        args = (sim.direct_model._address, sim.direct._address, sim.direct.ctrl, np.array(sim._direct_fams), -1)
    else:
        args = (sim.rig_model._address, sim.rig._address, sim.rig.ctrl, np.array(sim.idx.fams), sim.idx.cylinder)
    with callbacks.installed():
        return timed(lambda: _replay(*args, rec.pressure, rec["u_cmd"], sim.substeps))[1:]


def timings(model: str, h: float, ctl: str) -> dict[str, float]:
    """Best-of-REPEATS times of one 3 s case, taken in turn: each loop's emulation (wall_s) and
    case (wall and CPU), and the bare rig and twin."""
    c = case(model, h, ctl)
    sims = {"python": Simulation(c, compiled=False), "compiled": Simulation(c)}
    rec = sims["python"].run()
    sims["compiled"].run(), bare(sims["compiled"], rec, False)  # warm
    best: dict[str, float] = {}

    def keep(name: str, value: float) -> None:
        best[name] = min(best.get(name, float("inf")), value)

    for _ in range(REPEATS):
        for name, sim in sims.items():
            run, wall, cpu = timed(sim.run)
            keep(name, run.wall_s)
            keep(name + " case", wall)
            keep(name + " case cpu", cpu)
        rig, twin = bare(sims["compiled"], rec, False), bare(sims["compiled"], rec, True)
        keep("bare", rig[0])
        keep("bare case", rig[0] + twin[0])
        keep("bare case cpu", rig[1] + twin[1])
    return best


def main() -> None:
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    print(f"famsim benchmark, mujoco {mujoco.__version__}, one core, best of {REPEATS} taken in turn; "
          f"RTF = real-time factor (3 s simulated / time)\n"
          f"emulation = rig + controller + recording (wall_s); case = + desired twin, as a user waits;\n"
          f"bare = mj_step alone, compiled, along the same trajectory; ratios are speeds (>1: faster)\n")
    print(f"{'':<14} {'':>8} {'':>8} {'emulation RTF, wall':^30} {'case RTF, wall':^24} "
          f"{'case RTF, thread CPU time':^33}")
    print(f"{'model':<14} {'h (s)':>8} {'dx(h/2)':>8} {'python':>7} {'compiled':>8} {'bare':>6} {'c/bare':>7} "
          f"{'python':>7} {'compiled':>8} {'bare':>6} {'python':>7} {'compiled':>8} {'bare':>6} {'c/bare':>7} "
          f"{'c/py':>6}")
    rtf = {}
    for model in ("full", "reduced", "fast"):
        h, change = fast_step() if model == "fast" else converged_step(model)
        for ctl in ("pi", "pi_ff"):
            t = timings(model, h, ctl)
            r = {k: 3.0 / v for k, v in t.items()}
            rtf[model, ctl] = r
            print(f"{model + ' ' + ctl:<14} {h:>8.1e} {100 * change:>7.3f}% {r['python']:>7.1f} {r['compiled']:>8.1f} "
                  f"{r['bare']:>6.1f} {t['bare'] / t['compiled']:>6.2f}x {r['python case']:>7.1f} "
                  f"{r['compiled case']:>8.1f} {r['bare case']:>6.1f} {r['python case cpu']:>7.1f} "
                  f"{r['compiled case cpu']:>8.1f} {r['bare case cpu']:>6.1f} "
                  f"{t['bare case cpu'] / t['compiled case cpu']:>6.2f}x "
                  f"{t['python case cpu'] / t['compiled case cpu']:>5.2f}x")
    for ctl in ("pi", "pi_ff"):
        full, fast = rtf["full", ctl], rtf["fast", ctl]
        print(f"fast / full, {ctl}: compiled emulation {fast['compiled'] / full['compiled']:.2f}x, "
              f"compiled case (CPU) {fast['compiled case cpu'] / full['compiled case cpu']:.2f}x; "
              f"x_act NRMSE of fast at 1 ms against full at its step: "
              f"{100 * fast_nrmse(ctl):.3f} % of the peak")
    print("\nthe whole `famsim run` on all cores: benchmarks/bench_main_job.py")


if __name__ == "__main__":
    main()
