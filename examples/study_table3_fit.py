"""Study: seed Table 3 fitted, the loop and the FAM stiffness of the paper's experiment
(scenes/studies/table3_fit.yaml).

    python examples/study_table3_fit.py     # -> runs/studies/table3_fit/ (--readme: the figure into
                                            #    assets/figures/, the fit into table3_fitted.yaml)

The paper reports only the damped frequencies of its experiment's emulated responses (Table 3).
With a fast position loop the Table 2 loads (zeta = 15-25) are overdamped on this model; a slow
loop rings, since the FAM (a stiff spring) pulls on a piston that follows x_ref late and a late
spring is negative damping (docs/model.md §9).

The FAM is the paper's own model (eq. 13-15, ``fam.model: kappa``) with the Fig. 7 FAM's length
and braid angle (the model has no radius), whose coefficients the paper took from another FAM and
says differ from the experiment's. famsim fit's solver identifies the proportional gain
``controller.kp`` and the slope of the blocked-force fit, ``fam.f_fit[0]`` (eq. 15): with the
free-strain fit held (Meller's), the FAM's stiffness at any strain is proportional to its blocked
force, so what the data pin is the stiffness at the operating point. The data are the six
omega_d of Table 3, each read from the emulated step response by famsim's own step metrics, and
the paper's remark on zeta = 25, "difficult to obtain because it was so heavily damped": a
zeta = 25 response *barely rings* when it overshoots by at most BARELY_PCT (5 %); what it
overshoots beyond that is a residual, 1 % of overshoot weighing as RINGING_WEIGHT % of omega_d
(a soft constraint; the test checks that zeta = 25 does ring).

What the data cannot decide: a transport delay in the loop adds the lag a slower gain would, so
the fit is made again with the delay held at each of DELAYS_MS (the profile; each starts where the
previous ended). omega_d fits as well at each, with another gain and another FAM: Table 3 gives
the loop's phase at omega_d, not its gain.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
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
from famsim.config.scene import load_scene, with_overrides  # noqa: E402
from famsim.fit import replay, solve  # noqa: E402
from famsim.fit.keys import parse_keys  # noqa: E402
from famsim.metrics.response import response_metrics  # noqa: E402
from famsim.model.parameters import cylinder_vector, fam_vector  # noqa: E402
from famsim.physics import fam as fm  # noqa: E402
from famsim.physics import hydraulics as hy  # noqa: E402
from outputs import ROOT, publish, readme_flag  # noqa: E402  (examples/outputs.py)

PAPER_TABLE3 = {"m5_z20": 7.12, "m6_z20": 5.85, "m7_z20": 5.44,
                "m5_z15": 8.36, "m6_z15": 7.95, "m7_z15": 7.54}
KEYS = "controller.kp=20:2000,fam.f_fit[0]=2e-4:3e-3"
BARELY_PCT = 5.0  # a zeta = 25 response that overshoots by at most this barely rings
RINGING_WEIGHT = 20.0  # 1 % of overshoot beyond BARELY_PCT weighs as a 20 % error of omega_d
DELAYS_MS = (0.0, 15.0, 30.0)  # the profile: the first is the scene's (no delay), the fit shipped
SCENE = scene_path("studies/table3_fit.yaml")
STILL = 1e-5  # m: a response that moves less has no step metrics


@functools.cache  # once a worker: reading the scene is 20 ms, a rollout 0.3 s
def _scene_keys():
    scene = load_scene(SCENE)
    return scene, parse_keys([KEYS], scene.cases[0])


def _case(case_name: str, values, delay_ms: float):
    scene, keys = _scene_keys()
    case = replay.with_values(scene.case(case_name), keys, np.asarray(values))
    return with_overrides(case, controller={"delay_s": delay_ms / 1e3}) if delay_ms else case


def metrics(case_name: str, values, delay_ms: float = 0.0) -> dict:
    """The emulated step response's metrics of one case at the keys' ``values`` and the delay."""
    try:
        sim = replay.simulate(_case(case_name, values, delay_ms))
    except Exception:  # noqa: BLE001 - a diverged trial: the solver steps back
        return {"wd_rad_s": None, "overshoot_pct": None, "x_ss": None}
    return response_metrics(sim["t"], sim["x_act"], STILL)


def _residual(args: tuple[str, tuple, float]) -> float:
    """A Table 3 case's relative error of omega_d (NaN: it did not ring), or a zeta = 25 case's
    weighted overshoot beyond BARELY_PCT."""
    m = metrics(*args)
    if args[0] not in PAPER_TABLE3:
        return RINGING_WEIGHT * max((m["overshoot_pct"] or 0.0) - BARELY_PCT, 0.0) / 100.0
    return math.nan if m["wd_rad_s"] is None else m["wd_rad_s"] / PAPER_TABLE3[args[0]] - 1.0


def _rms(cases: dict) -> float:
    """omega_d's rms relative error over Table 3; a case that does not ring counts as 100 %."""
    err = [cases[n]["wd_rad_s"] / w - 1.0 if cases[n]["wd_rad_s"] else 1.0 for n, w in PAPER_TABLE3.items()]
    return float(np.sqrt(np.mean(np.square(err))))


def main() -> None:
    readme = readme_flag(__doc__.splitlines()[0])
    out = ROOT / "runs" / "studies" / "table3_fit"
    out.mkdir(parents=True, exist_ok=True)
    scene, keys = _scene_keys()
    names = [c.name for c in scene.cases]
    fits = []  # per delay: (delay_ms, FitResult, {case: metrics})
    with cf.ProcessPoolExecutor(os.cpu_count()) as pool:
        start = np.array([k.value(scene.cases[0]) for k in keys])
        for delay in DELAYS_MS:
            print(f"-- fit with a transport delay of {delay:g} ms in the loop")

            def evaluate(points: list[np.ndarray], delay=delay) -> list[np.ndarray]:
                jobs = [(n, tuple(p), delay) for p in points for n in names]
                return list(np.array(list(pool.map(_residual, jobs))).reshape(len(points), len(names)))

            res = solve.least_squares(evaluate, [k.name for k in keys], start, [k.lo for k in keys],
                                      [k.hi for k in keys], rel_step=0.02, max_iter=20, progress=print)
            rows = pool.map(metrics, names, [tuple(res.value)] * len(names), [delay] * len(names))
            fits.append((delay, res, dict(zip(names, rows, strict=True))))
            start = res.value  # the next delay starts where this one ended
    _, res, cases = fits[0]
    case0 = scene.cases[0]
    cyl = cylinder_vector(case0)
    gain = 0.5 * (hy.valve_velocity(1.0, 0.0, cyl) - hy.valve_velocity(-1.0, 0.0, cyl))
    p = case0.pressure.value
    profile = [{"delay_ms": d, "wd_rms_error": _rms(cs), "kp": float(r.value[0]), "f_fit0": float(r.value[1]),
                "loop_bandwidth_rad_s": float(r.value[0] * gain),
                "blocked_force_N": fm.f_fit(p, r.value[1], case0.fam.f_fit[1]),
                "z25_overshoot_pct": [cs[n]["overshoot_pct"] or 0.0 for n in names if n.endswith("z25")],
                "converged": r.converged} for d, r, cs in fits]
    blocked = {"start": fm.f_fit(p, *case0.fam.f_fit), "fitted": profile[0]["blocked_force_N"]}
    fitted = [replay.with_values(c, keys, res.value) for c in scene.cases]
    k_fam = {f.name: fm.fam_stiffness(p, cases[f.name]["x_ss"] / f.fam.L0, fam_vector(f))
             for f in fitted if cases[f.name]["x_ss"] is not None}
    kp = res.value[0]
    print(f"\nomega_d rms error {100 * _rms(cases):.2f} % (six cases); loop bandwidth kp g_v = "
          f"{kp * gain:.2f} rad/s (g_v {gain:.4f} m/s per V); blocked force at {p / 1e3:.2f} kPa "
          f"{blocked['fitted']:.1f} N (start {blocked['start']:.1f} N); FAM stiffness at the operating "
          f"point {min(k_fam.values()):.0f}-{max(k_fam.values()):.0f} N/m")
    print(f"solver: {res.status} after {res.iterations} iterations ({res.evaluations} rollouts, "
          f"{res.wall_s:.0f} s); converged: {res.converged}" + ("" if res.converged else
          " (a Gauss-Newton step predicts a gain the piecewise cost does not give)"))
    for i, n in enumerate(res.names):
        lo, hi = res.ci95[i]
        print(f"  {n:22} {res.value[i]:10.4g}  95 %: {lo:10.4g} .. {hi:10.4g}  "
              f"{res.unidentified.get(n, 'identified')}")
    print(f"{'case':8} {'wd sim':>7} {'paper':>6} {'error':>7} {'OS %':>6}")
    for c in scene.cases:
        m, w = cases[c.name], PAPER_TABLE3.get(c.name)
        wd = m["wd_rad_s"]
        e = "-" if w is None or wd is None else f"{100 * (wd / w - 1):+.1f} %"
        shown = (f"{wd:.2f}" if wd is not None else "-", f"{w:.2f}" if w is not None else "-")
        print(f"{c.name:8} {shown[0]:>7} {shown[1]:>6} {e:>7} {m['overshoot_pct'] or 0.0:6.1f}")
    print("\nwhat Table 3 cannot decide (the same fit with the delay held):")
    for q in profile:
        print(f"  delay {q['delay_ms']:4.0f} ms: omega_d rms {100 * q['wd_rms_error']:.2f} %, "
              f"kp {q['kp']:.0f} V/m "
              f"({q['loop_bandwidth_rad_s']:.1f} rad/s), blocked force {q['blocked_force_N']:.0f} N, "
              "zeta = 25 overshoot " + " / ".join(f"{o:.1f}" for o in q["z25_overshoot_pct"]) + " %")
    doc = {**res.as_dict(), "wd_rms_error": _rms(cases), "loop_bandwidth_rad_s": kp * gain,
           "valve_gain_m_s_V": gain,
           "blocked_force_N": blocked, "fam_stiffness_N_m": k_fam, "barely_ringing_pct": BARELY_PCT,
           "ringing_weight": RINGING_WEIGHT, "delay_profile": profile,
           "cases": {n: {"wd_rad_s": r["wd_rad_s"], "overshoot_pct": r["overshoot_pct"],
                         "paper_wd_rad_s": PAPER_TABLE3.get(n)} for n, r in cases.items()}}
    (out / "fit.json").write_text(json.dumps(doc, indent=2))
    (out / "table3_fitted.yaml").write_text(fitted_scene(scene, keys, res.value))
    _figure(scene, cases, res, kp * gain, blocked["fitted"], k_fam, profile, out / "study_table3_fit.png")
    publish(out / "study_table3_fit.png", readme)
    if readme:
        shutil.copyfile(out / "table3_fitted.yaml", SCENE.with_name("table3_fitted.yaml"))
        print(f"wrote {SCENE.with_name('table3_fitted.yaml')}")


def _figure(scene, cases: dict, res, bandwidth: float, blocked: float, k_fam: dict, profile: list,
            path) -> None:
    fig, (ax, ax2, ax3) = plt.subplots(1, 3, figsize=(13.5, 4.9), gridspec_kw={"width_ratios": [1.3, 1, 1]})
    for zeta, colour in ((15, "C2"), (20, "C3"), (25, "C4")):
        sel = [c.name for c in scene.cases if c.name.endswith(f"z{zeta}")]
        m = [int(n[1]) for n in sel]
        ax.plot(m, [cases[n]["wd_rad_s"] or np.nan for n in sel], "s--", color=colour, mfc="none",
                label=f"\u03b6 = {zeta}: emulated, fitted")
        if zeta != 25:
            ax.plot(m, [PAPER_TABLE3[n] for n in sel], "^:", color=colour, ms=9,
                    label=f"\u03b6 = {zeta}: paper's Table 3")
        ax2.plot(m, [cases[n]["overshoot_pct"] or 0.0 for n in sel], "o-", color=colour,
                 label=f"\u03b6 = {zeta}")
    ax2.axhline(BARELY_PCT, color="0.5", ls=":", lw=1)
    ax2.text(7.0, BARELY_PCT, f" barely ringing: \u2264 {BARELY_PCT:.0f} %", fontsize=8, va="bottom",
             ha="right", color="0.4")
    ax.set_xlabel("m_des (kg)")
    ax.set_ylabel("damped natural frequency \u03c9d (rad/s)")
    ax.set_title(f"fitted: kp {res.value[0]:.0f} V/m (loop {bandwidth:.1f} rad/s), FAM "
                 f"{min(k_fam.values()) / 1e3:.1f}-{max(k_fam.values()) / 1e3:.1f} kN/m\n(blocked force "
                 f"{blocked:.0f} N at 30 psi); \u03c9d rms error {100 * _rms(cases):.1f} %", fontsize=10)
    ax.legend(fontsize=8)
    ax2.set_xlabel("m_des (kg)")
    ax2.set_ylabel("overshoot of the emulated response (%)")
    ax2.set_title("how much each response rings (paper: \u03b6 = 25 barely)", fontsize=10)
    ax2.legend(fontsize=8)
    for a in (ax, ax2):
        a.set_xticks([5, 6, 7])
        a.grid(alpha=0.3)
    d = [q["delay_ms"] for q in profile]
    ax3.plot(d, [100 * q["wd_rms_error"] for q in profile], "ko-", label="\u03c9d rms error (%)")
    ax3.set_ylim(0, 10)
    ax3.set_xlabel("transport delay held in the loop (ms)")
    ax3.set_ylabel("\u03c9d rms error (%)")
    ax3.grid(alpha=0.3)
    ax4 = ax3.twinx()
    ax4.plot(d, [q["loop_bandwidth_rad_s"] for q in profile], "s--", color="C0", label="fitted loop (rad/s)")
    ax4.plot(d, [q["blocked_force_N"] / 10 for q in profile], "d--", color="C1",
             label="fitted blocked force at 30 psi \u00f7 10 (N)")
    ax4.set_ylim(0, 20)
    ax4.set_ylabel("fitted loop kp g_v (rad/s); blocked force \u00f7 10 (N)")
    lines = ax3.get_lines() + ax4.get_lines()
    ax3.legend(lines, [x.get_label() for x in lines], fontsize=8, loc="lower left")
    for i, q in enumerate(profile):  # how near each fit sits to the ringing limit
        ax3.annotate(f"\u03b6 = 25: \u2264 {max(q['z25_overshoot_pct']):.1f} %",
                     (q["delay_ms"], 100 * q["wd_rms_error"]), textcoords="offset points", xytext=(0, -13),
                     ha="left" if i == 0 else "right" if i == len(profile) - 1 else "center", fontsize=8)
    ax3.set_title("what Table 3 cannot decide: \u03c9d fits as well at each delay,\n"
                  "with another gain and FAM", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
