"""``famsim compare``: a scene against recordings of the rig, signal by signal.

Each recording's inputs (its FAM pressure; in ``replay`` mode its valve command, open loop, in
``closed`` mode the scene's own controller) drive its case (:mod:`famsim.fit.replay`); every
measured output is overlaid with the simulated one in a figure and measured by the NRMSE (of
the measured range), the delay of the simulation behind the measurement (cross-correlation,
:func:`famsim.metrics.response.delay_s`) and, for the piston, the step metrics of both
(:func:`famsim.metrics.response.response_metrics`) where the recording's input (its FAM pressure,
else its replayed valve command) is one step; for a multisine or a staircase it says there are
none. ``compare.json`` holds them.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from famsim.apps.fit import UNITS
from famsim.apps.outputs import Mark, staged, writing
from famsim.config.dataspec import is_input
from famsim.config.scene import CaseConfig, Scene
from famsim.fit import replay as rp
from famsim.measurements import Measured
from famsim.metrics.response import delay_s, final_value, response_metrics, step_start

STEP_KEYS = ("x_ss", "overshoot_pct", "t_peak", "wd_rad_s", "zeta_app")


def compare_mark(scene: Scene) -> Mark:
    return Mark("compare", scene.name)


def compare(case: CaseConfig, meas: Measured, folder: Path, tag: str) -> tuple[rp.Target, dict, dict]:
    """The simulated signals of one recording and their metrics against it."""
    outputs = tuple(s for s in meas.signals if not is_input(s) or (meas.mode == "closed" and s == "u_cmd"))
    meas = Measured(meas.source, meas.t, meas.signals, meas.mode, outputs, meas.case)
    tg = rp.Target.of(case, meas, folder, tag)
    sim = rp.simulate(tg.case)
    metrics = {}
    for s, y in tg.measured.items():
        metrics[s] = {"nrmse": rp.nrmse(sim[s], y),
                      "delay_ms": 1e3 * delay_s(tg.t, sim[s][: len(y)], y) if np.ptp(y) > 0 else None}
    if "x_act" in tg.measured:
        drive = next((s for s in ("P_fam", "P_mu1") if s in meas.signals),
                     "u_cmd" if meas.mode == "replay" else None)
        t0 = None if drive is None else step_start(tg.t, np.interp(tg.t, meas.t, meas[drive]))
        if t0 is None:  # the piston's response to a multisine or a staircase has no step metrics
            metrics["x_act"]["step"] = None
            metrics["x_act"]["not_a_step"] = f"{drive or 'the input'} is not one step"
        else:
            y = tg.measured["x_act"]
            still = 5.0 * tg.sigma["x_act"]
            sign = 1.0 if final_value(y) >= float(y[0]) else -1.0  # a falling response read as a rise
            m_sim = response_metrics(tg.t, sign * sim["x_act"][: len(y)], still, t0)
            m_meas = response_metrics(tg.t, sign * y, still, t0)
            for m in (m_sim, m_meas):
                m["x_ss"] *= sign
            metrics["x_act"]["step"] = {k: {"simulated": m_sim[k], "measured": m_meas[k]} for k in STEP_KEYS}
            metrics["x_act"]["t_step"] = t0
    return tg, sim, metrics


def run_compare(scene: Scene, recordings: list[tuple[CaseConfig, Measured]], out: Path,
                closed: bool = False) -> dict:
    """Compare every recording and write ``out`` (figures, compare.json); return the metrics."""
    results, figs = {}, []
    with tempfile.TemporaryDirectory(prefix="famsim-compare-") as tmp:
        for i, (case, meas) in enumerate(recordings):
            if closed:
                meas = Measured(meas.source, meas.t, meas.signals, "closed", meas.fit, meas.case)
            tag = f"{i + 1}_{Path(meas.source.split(': ')[-1]).stem}"[:60]
            tg, sim, metrics = compare(case, meas, Path(tmp), tag)
            results[tag] = {"source": meas.source, "case": case.name, "mode": meas.mode, "signals": metrics}
            figs.append((tg, sim))
    with staged(out, compare_mark(scene)) as tmp_out, writing(out):
        (tmp_out / "compare.json").write_text(json.dumps(results, indent=2))
        for tg, sim in figs:
            _figure(tg, sim, tmp_out / f"compare_{tg.name}.png")
    return results


def _figure(tg: rp.Target, sim: dict, path: Path) -> None:
    sigs = list(tg.measured)
    fig = Figure(figsize=(9.0, 2.0 + 1.6 * len(sigs)))
    axes = fig.subplots(len(sigs), 1, squeeze=False, sharex=True)
    for ax, s in zip(axes[:, 0], sigs, strict=True):
        f, unit = UNITS.get(s, (1.0, "SI"))
        y = tg.measured[s]
        ax.plot(tg.t, f * y, color="0.6", lw=1.6, label="measured")
        ax.plot(tg.t, f * sim[s][: len(y)], color="tab:red", lw=0.9, ls="--", label="simulated")
        ax.set_ylabel(f"{s} ({unit})", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"{tg.name} ({tg.case.controller.type}): measured vs. simulated", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def rows(results: dict) -> list[str]:
    """The printed table: one line per recording and signal."""
    out = [f"{'recording':<24} {'signal':<8} {'NRMSE %':>8} {'delay ms':>9}"]
    for tag, r in results.items():
        for s, m in r["signals"].items():
            d = "-" if m["delay_ms"] is None else f"{m['delay_ms']:.2f}"
            out.append(f"{tag:<24} {s:<8} {100 * m['nrmse']:8.3f} {d:>9}")
            if m.get("step"):
                st = m["step"]
                parts = [f"{k} {_v(st[k]['simulated'])} / {_v(st[k]['measured'])}" for k in STEP_KEYS]
                out.append(f"{'':<24} step at {m['t_step']:.3f} s, sim / meas: " + ", ".join(parts))
            elif "not_a_step" in m:
                out.append(f"{'':<24} no step metrics: {m['not_a_step']}")
    return out


def _v(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"
