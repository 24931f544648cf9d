"""Study: seed Table 3 fitted, the loop and the FAM stiffness of the paper's experiment
(scenes/studies/table3_fit.yaml).

    python examples/study_table3_fit.py     # -> runs/studies/table3_fit/ (--readme: the figure into
                                            #    assets/figures/, the fit into table3_fitted.yaml)

The paper reports only the damped frequencies of its experiment's emulated responses (Table 3).
With a fast position loop the Table 2 loads (zeta = 15-25) are overdamped on this model; a
slow loop rings, since the FAM (a stiff spring) pulls on a piston that follows x_ref late and a
late spring is negative damping (docs/model.md §9). famsim fit's solver identifies the
proportional gain ``controller.kp``, the Fig. 7 FAM's ``fam.bladder_modulus`` (its stiffness at
the operating point) and the sonic conductance of the FAM's pneumatic valve,
``bundle.sonic_conductance`` (how fast the 30 psi "step" fills the FAM), from the six omega_d
of Table 3, each read from the emulated step response by famsim's own step metrics, and from
the paper's remark on zeta = 25, "difficult to obtain because it was so heavily damped": a
zeta = 25 response *barely rings* when it overshoots by at most BARELY_PCT (5 %), and what it
overshoots beyond that is a residual (1 % of overshoot weighing as a 1 % error of omega_d).
omega_d is mostly the loop's, the overshoot mostly the input's: a fill as slow as the ringing rounds
the step. A transport delay or a slow spool in the loop does not help (both went to their
bounds, README "Table 3 fitted").
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
import shutil

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from famsim.apps.fit import fitted_scene  # noqa: E402
from famsim.config.paths import scene_path  # noqa: E402
from famsim.config.scene import load_scene  # noqa: E402
from famsim.fit import replay, solve  # noqa: E402
from famsim.fit.keys import parse_keys  # noqa: E402
from famsim.metrics.response import response_metrics  # noqa: E402
from famsim.model.parameters import cylinder_vector  # noqa: E402
from famsim.physics import hydraulics as hy  # noqa: E402
from outputs import ROOT, publish, readme_flag  # noqa: E402  (examples/outputs.py)

PAPER_TABLE3 = {"m5_z20": 7.12, "m6_z20": 5.85, "m7_z20": 5.44, "m5_z15": 8.36, "m6_z15": 7.95, "m7_z15": 7.54}
KEYS = "controller.kp=20:2000,fam.bladder_modulus=3e4:2e6,bundle.sonic_conductance=1e-10:1e-8"
BARELY_PCT = 5.0  # a zeta = 25 response that overshoots by at most this barely rings
SCENE = scene_path("studies/table3_fit.yaml")
STILL = 1e-5  # m: a response that moves less has no step metrics


def metrics(case_name: str, values: np.ndarray) -> dict:
    """The emulated step response's metrics of one case at the keys' ``values``, and the time the
    FAM pressure takes to 90 % of its final value (``t90_pressure_s``)."""
    scene = load_scene(SCENE)
    case = scene.case(case_name)
    case = replay.with_values(case, parse_keys([KEYS], case), values)
    try:
        sim = replay.simulate(case)
    except Exception:  # noqa: BLE001 - a diverged trial: the solver steps back
        return {"wd_rad_s": None, "overshoot_pct": None, "t90_pressure_s": None}
    p = sim["P_mu1"]
    t90 = float(sim["t"][np.argmax(p >= 0.9 * p[-1])])
    return {**response_metrics(sim["t"], sim["x_act"], STILL), "t90_pressure_s": t90}


def _residual(args: tuple[str, tuple]) -> float:
    """A Table 3 case's relative error of omega_d (NaN: it did not ring), or a zeta = 25 case's
    overshoot beyond BARELY_PCT as a fraction."""
    m = metrics(args[0], np.array(args[1]))
    if args[0] not in PAPER_TABLE3:
        return max((m["overshoot_pct"] or 0.0) - BARELY_PCT, 0.0) / 100.0
    return math.nan if m["wd_rad_s"] is None else m["wd_rad_s"] / PAPER_TABLE3[args[0]] - 1.0


def main() -> None:
    readme = readme_flag(__doc__.splitlines()[0])
    out = ROOT / "runs" / "studies" / "table3_fit"
    out.mkdir(parents=True, exist_ok=True)
    scene = load_scene(SCENE)
    keys = parse_keys([KEYS], scene.cases[0])
    names = [c.name for c in scene.cases]
    with cf.ProcessPoolExecutor(os.cpu_count()) as pool:
        def evaluate(points: list[np.ndarray]) -> list[np.ndarray]:
            jobs = [(n, tuple(p)) for p in points for n in names]
            return list(np.array(list(pool.map(_residual, jobs))).reshape(len(points), len(names)))

        start = np.array([k.value(scene.cases[0]) for k in keys])
        res = solve.least_squares(evaluate, [k.name for k in keys], start, [k.lo for k in keys],
                                  [k.hi for k in keys], rel_step=0.02, max_iter=20, progress=print)
        rows = list(pool.map(metrics, [c.name for c in scene.cases], [res.value] * len(scene.cases)))
    cases = {c.name: r for c, r in zip(scene.cases, rows, strict=True)}
    err = np.array([cases[n]["wd_rad_s"] / PAPER_TABLE3[n] - 1.0 for n in PAPER_TABLE3])
    rms = float(np.sqrt(np.mean(err**2)))
    kp, modulus, conductance = res.value
    fill = cases[scene.cases[0].name]["t90_pressure_s"]
    gain = 0.5 * (hy.valve_velocity(1.0, 0.0, cylinder_vector(scene.cases[0]))
                  - hy.valve_velocity(-1.0, 0.0, cylinder_vector(scene.cases[0])))
    print(f"\nomega_d rms error {100 * rms:.2f} % (six cases); loop bandwidth kp g_v = {kp * gain:.2f} rad/s "
          f"(g_v {gain:.4f} m/s per V); bladder modulus {modulus / 1e3:.0f} kPa; sonic conductance "
          f"{conductance:.3g} m^3/(s Pa): the FAM at 90 % of its pressure {fill:.2f} s after the step")
    for i, n in enumerate(res.names):
        lo, hi = res.ci95[i]
        print(f"  {n:22} {res.value[i]:10.4g}  95 %: {lo:10.4g} .. {hi:10.4g}  {res.unidentified.get(n, 'identified')}")
    print(f"{'case':8} {'wd sim':>7} {'paper':>6} {'error':>7} {'OS %':>6}")
    for c in scene.cases:
        m, p = cases[c.name], PAPER_TABLE3.get(c.name)
        wd = m["wd_rad_s"]
        e = "-" if p is None or wd is None else f"{100 * (wd / p - 1):+.1f} %"
        print(f"{c.name:8} {'-' if wd is None else f'{wd:.2f}':>7} {'-' if p is None else f'{p:.2f}':>6} {e:>7} "
              f"{m['overshoot_pct'] or 0.0:6.1f}")
    doc = {**res.as_dict(), "wd_rms_error": rms, "loop_bandwidth_rad_s": kp * gain, "valve_gain_m_s_V": gain,
           "t90_pressure_s": fill, "barely_ringing_pct": BARELY_PCT,
           "cases": {n: {"wd_rad_s": r["wd_rad_s"], "overshoot_pct": r["overshoot_pct"],
                         "paper_wd_rad_s": PAPER_TABLE3.get(n)} for n, r in cases.items()}}
    (out / "fit.json").write_text(json.dumps(doc, indent=2))
    (out / "table3_fitted.yaml").write_text(fitted_scene(scene, keys, res.value))
    _figure(scene, cases, res, rms, kp * gain, fill, out / "study_table3_fit.png")
    publish(out / "study_table3_fit.png", readme)
    if readme:
        shutil.copyfile(out / "table3_fitted.yaml", SCENE.with_name("table3_fitted.yaml"))
        print(f"wrote {SCENE.with_name('table3_fitted.yaml')}")


def _figure(scene, cases: dict, res, rms: float, bandwidth: float, fill: float, path) -> None:
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.4), gridspec_kw={"width_ratios": [1.3, 1]})
    for zeta, colour in ((15, "C2"), (20, "C3"), (25, "C4")):
        sel = [c.name for c in scene.cases if c.name.endswith(f"z{zeta}")]
        m = [int(n[1]) for n in sel]
        ax.plot(m, [cases[n]["wd_rad_s"] or np.nan for n in sel], "s--", color=colour, mfc="none",
                label=f"\u03b6 = {zeta}: emulated, fitted loop")
        if zeta != 25:
            ax.plot(m, [PAPER_TABLE3[n] for n in sel], "^:", color=colour, ms=9, label=f"\u03b6 = {zeta}: paper's Table 3")
        ax2.plot(m, [cases[n]["overshoot_pct"] or 0.0 for n in sel], "o-", color=colour, label=f"\u03b6 = {zeta}")
    kp, modulus, _ = res.value
    ax2.axhline(BARELY_PCT, color="0.5", ls=":", lw=1)
    ax2.text(7.0, BARELY_PCT, f" barely ringing: \u2264 {BARELY_PCT:.0f} %", fontsize=7, va="bottom", ha="right",
             color="0.4")
    ax.set_xlabel("m_des (kg)")
    ax.set_ylabel("damped natural frequency \u03c9d (rad/s)")
    ax.set_title(f"fitted: kp {kp:.0f} V/m (bandwidth {bandwidth:.1f} rad/s), "
                 f"bladder {modulus / 1e3:.0f} kPa,\n"
                 f"FAM filled to 90 % in {fill:.2f} s; \u03c9d rms error {100 * rms:.1f} %", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax2.set_xlabel("m_des (kg)")
    ax2.set_ylabel("overshoot of the emulated response (%)")
    ax2.set_title("how much each response rings (paper: \u03b6 = 25 barely)", fontsize=9)
    ax2.legend(fontsize=7)
    ax2.grid(alpha=0.3)
    for a in (ax, ax2):
        a.set_xticks([5, 6, 7])
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
