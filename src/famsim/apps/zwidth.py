"""Z-width of the emulation: the (m, k, c) the rig renders stably, and passively (docs/model.md §9.1).

Two answers side by side:

- the linear loop model (:mod:`famsim.metrics.loop`): per (m, k), the least damping c at which
  the FAM on the emulation is stable (Nyquist of 1 + k_F Y_emu), and the least at which the rig's
  impedance is passive over a band (Re Z_emu >= 0);
- direct time-domain runs: the pressure ramped to its value over RAMP_S, then held; the run is
  unstable if it diverges or if the piston's ringing does not decay: the deviation of x_act
  about its mean over the last quarter of the run is at least DECAY_LIMIT times that over the
  second quarter, and above SETTLED_M (what the seals' stiction leaves). (Not the error
  x_act - x_des: an emulation that damps more than the desired load has an error that grows
  while the desired one rings on, and is stable.) Half the run apart,
  DECAY_LIMIT = 0.8 passes any decay faster than 0.074/s (the most lightly damped load of the
  Z-width study decays at c / 2m = 0.15/s); an unstable emulation grows, or saturates in a
  limit cycle.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from famsim.config.scene import CaseConfig, with_overrides
from famsim.errors import DivergenceError
from famsim.metrics.loop import coupled_stable, operating_point, passive, smallest_damping
from famsim.metrics.response import delay_s
from famsim.sim.simulation import Simulation

RAMP_S = 0.5  # a ramp rings the coupled mode at ~5 % of a step's amplitude: no rope, no end stop
DURATION_S = 6.0
DECAY_LIMIT = 0.8  # last quarter / second quarter RMS of x_act at or above this: not decaying
SETTLED_M = 2e-6  # below this RMS the error has settled (stick-slip of the seals is ~1 um)


def with_damping(case: CaseConfig, c: float) -> CaseConfig:
    """The case with its load's damping set to c (N s/m) through zeta = c / (2 sqrt(k m))."""
    load = case.load
    return with_overrides(case, load={"zeta": c / (2.0 * math.sqrt(load.k * load.m))})


@dataclass(frozen=True)
class Probe:
    """One direct time-domain run."""

    stable: bool
    diverged: bool
    decay: float | None  # RMS ratio about the mean, last quarter / second quarter (None if diverged)
    tracking_delay_s: float | None  # x_act behind x_ref


def probe(case: CaseConfig) -> Probe:
    """Run the case from rest (pressure ramped over RAMP_S, DURATION_S long) and judge it."""
    case = with_overrides(case, pressure={"type": "ramp", "ramp_time": RAMP_S}, sim={"duration": DURATION_S})
    try:
        rec = Simulation(case).run()
    except DivergenceError:
        return Probe(False, True, None, None)
    x = rec["x_act"]
    n = len(x)
    rms = [float(np.std(x[a:b])) for a, b in ((n // 4, n // 2), (3 * n // 4, n))]
    decay = rms[1] / rms[0] if rms[0] > 0.0 else 0.0
    stable = decay < DECAY_LIMIT or rms[1] < SETTLED_M
    return Probe(stable, False, decay, delay_s(rec["t"], rec["x_act"], rec["x_ref"]))


def probe_all(cases: list[CaseConfig], workers: int | None = None) -> list[Probe]:
    """:func:`probe` for each case, in worker processes (results in the order given)."""
    with cf.ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(probe, cases))


@dataclass(frozen=True)
class Boundary:
    """Per k (N/m) of one mass and controller: the least c (N s/m) for stability and for
    passivity over the band (None where no c up to C_MAX is), and the FAM's k_F there."""

    k: np.ndarray
    c_stable: list[float | None]
    c_passive: list[float | None]
    k_fam: np.ndarray


def boundary(case: CaseConfig, ks: np.ndarray, band: tuple[float, float]) -> Boundary:
    """The linear model's Z-width boundaries of ``case`` (its mass and controller) over ``ks``."""
    stable, passive_c, k_fam = [], [], []
    for k in ks:
        at = with_overrides(case, load={"k": float(k)})
        op = operating_point(at)
        k_fam.append(op.k_fam)
        if not op.lifts:
            stable.append(None)
            passive_c.append(None)
            continue
        stable.append(smallest_damping(at, lambda c, op=op: coupled_stable(c, op)))
        passive_c.append(smallest_damping(at, lambda c, op=op: passive(c, band, op)))
    return Boundary(np.asarray(ks, float), stable, passive_c, np.asarray(k_fam))


def zwidth_figure(panels: list[dict], path, title: str) -> None:
    """Z-width maps in the c-k plane, one row per set-up and one column per mass: the linear
    model's stability boundary (unstable side shaded) and passivity boundary, the delay limit
    c = k_F T, and the time-domain probes. Each panel dict: row (its label), m, boundary,
    c_range, band_text, probes [(c, k, Probe)], delay_s (T or None), optional loads
    [(c, k, label)]."""
    rows = list(dict.fromkeys(p["row"] for p in panels))
    masses = sorted({p["m"] for p in panels})
    fig = Figure(figsize=(3.6 * len(masses) + 0.6, 3.3 * len(rows) + 0.7))
    axes = fig.subplots(len(rows), len(masses), squeeze=False, sharex=True, sharey=True)
    for p in panels:
        ax = axes[rows.index(p["row"])][masses.index(p["m"])]
        b: Boundary = p["boundary"]
        c_lo, c_hi = p["c_range"]
        known = [(c, k) for c, k in zip(b.c_stable, b.k, strict=True) if c is not None]
        if known:
            cs, ks = (np.array(v) for v in zip(*known, strict=True))
            ax.fill_betweenx(ks, c_lo, np.maximum(cs, c_lo), color="tab:red", alpha=0.13, lw=0)
            ax.plot(cs, ks, "-", color="tab:red", lw=1.8, label="stability limit, linear model (unstable: shaded)")
        passive_known = [(c, k) for c, k in zip(b.c_passive, b.k, strict=True) if c is not None]
        note = ""
        if passive_known:
            cs, ks = (np.array(v) for v in zip(*passive_known, strict=True))
            ax.plot(cs, ks, "--", color="tab:blue", lw=1.4, label=f"passive to its right (Re Z ≥ 0, {p['band_text']})")
        else:
            note = f"\nnot passive over {p['band_text']} for any c ≤ {c_hi:g}"
        if p["delay_s"]:
            ax.plot(b.k_fam * p["delay_s"], b.k, ":", color="k", lw=1.4, label="c = k_F T, T: tracking delay")
            note = f", T = {1e3 * p['delay_s']:.2f} ms" + note
        for c, k, pr in p["probes"]:
            if pr.stable:
                ax.plot(c, k, "o", ms=5, mfc="tab:green", mec="k", mew=0.4, label="run: stable")
            else:
                ax.plot(c, k, "x", ms=6, color="k", mew=1.4, label="run: unstable")
        for c, k, label in p.get("loads", ()):
            ax.plot(c, k, "*", ms=10, color="gold", mec="k", mew=0.5, label="Table 1 loads")
            ax.annotate(label, (c, k), textcoords="offset points", xytext=(-4, 6), fontsize=6)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(c_lo, c_hi)
        ax.grid(alpha=0.3, which="both")
        ax.set_title(f"{p['row']}, m = {p['m']:g} kg{note}", fontsize=8)
    handles = {}
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    for ax in axes[-1]:
        ax.set_xlabel("c (N s/m)")
    for row in axes:
        row[0].set_ylabel("k (N/m)")
    fig.suptitle(title, fontsize=10)
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=4, fontsize=8)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=100)
