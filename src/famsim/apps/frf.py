"""Frequency responses of the emulation: ``famsim frf`` (docs/model.md §9.1).

Each case runs with its FAM pressure excited about ``pressure.value`` (a chirp, multisine or
steps, periodic in 1/f1, after a raised-cosine lead-in). The first period after the lead-in lets
the response settle; the others are averaged. From the record:

- desired admittance: the twin's x_des against the FAM force on the twin, recomputed from its
  state through the FAM model (:func:`famsim.metrics.frf.felt_force`);
- emulated admittance: the piston's x_act against the force the FAM applies to the rig (the
  same recomputation at x_act). The load cell's ``F_cell`` is what the controller sees,
  filtered and noisy: the FAM does feel the filter's lag, which X/F_cell would hide; that
  estimate is written beside it (``cell_*`` columns);
- the linear predictions (:mod:`famsim.metrics.loop`), and the transparency bands of both.

With ``--input force`` (``pressure.input: force``) the pressure is held at ``pressure.value``
and the excitation is an external force F_e at the FAM end of the load (the rig's clevis, so
the load cell reads it, and the twin's mass): F in both admittances is then the FAM force plus
F_e, the force through the load-cell path, and F_e is the reference.

Outputs go to a temporary sibling folder renamed onto ``out`` only when every case has finished.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from famsim.apps.outputs import Mark, staged, writing
from famsim.apps.sweep import expand
from famsim.config.scene import CaseConfig, Scene, with_overrides
from famsim.errors import DivergenceError, SceneError
from famsim.metrics import frf as est
from famsim.metrics.loop import (OperatingPoint, desired_admittance, desired_excursion,
                                 emulated_admittance, operating_point)
from famsim.metrics.summary import json_safe, load_title
from famsim.model.build import is_limb
from famsim.model.checks import check_case
from famsim.sim.inputs import force_ticks
from famsim.sim.simulation import Simulation

DEFAULT_BAND = (0.5, 50.0)  # Hz
# Pa peak about a 30 psi operating point: +-4 mm of x for Table 1, enough to keep the seals sliding
# at the lowest line (at 20 kPa their dry friction broke the band at 0.5 Hz on 3 of the 9 loads);
# less where its motion would come within half way of the rope or the end stops (_default_scale)
DEFAULT_AMPLITUDE = 80e3
DEFAULT_FORCE = 10.0  # N peak of a clevis force: about +-1 mm of x for Table 1 (1 / (k + k_F))
PERIODS = 5  # periods of 1/f1 after the lead-in: one to settle, four averaged
MIN_PERIODS = 3  # one to settle, two to average (coherence needs more than one)
DESIRED_COHERENCE = 0.99  # lines where the desired estimate is checked against the analytic one


@dataclass(frozen=True)
class FrfOptions:
    """What the command line sets; None keeps the case's own excitation (or the defaults)."""

    band: tuple[float, float] | None = None
    excitation: str | None = None
    amplitude: float | None = None  # Pa, or N with a force input
    input: str | None = None  # pressure | force; None: the case's own
    duration: float | None = None  # the whole record, s; None: the case's own if its pressure is
    # an excitation, else lead-in + PERIODS / f1


def parse_band(text: str) -> tuple[float, float]:
    """``F1:F2`` in Hz."""
    try:
        f1, f2 = (float(v) for v in text.split(":"))
    except ValueError:
        raise SceneError("--band", text, "expected F1:F2 in Hz, e.g. 0.5:50") from None
    if not (0.0 < f1 < f2 and math.isfinite(f2)):
        raise SceneError("--band", text, "expected 0 < F1 < F2")
    return f1, f2


def excited_case(case: CaseConfig, opts: FrfOptions, source: str,
                 key: str) -> tuple[CaseConfig, tuple[str, str]]:
    """The case with its pressure an excitation about ``pressure.value`` and the record long
    enough for it, and where its amplitude was set (for errors about it); one clear SceneError
    for anything that cannot give a frequency response, before anything runs."""
    if is_limb(case) or case.bundle.mu_fams or case.task.type != "none":
        raise SceneError(source, f"{key}.load", "famsim frf needs a mass-spring-damper load with the "
                         "single FAM, without a task")
    p, rate = case.pressure, case.controller.rate_hz
    own = p.excitation
    f1, f2 = opts.band or ((p.f1_hz, p.f2_hz) if own else DEFAULT_BAND)
    band_src = (source, f"{key}.pressure.f1_hz") if own and not opts.band else ("--band", f"{f1:g}:{f2:g}")
    if opts.band and f2 >= 0.5 * rate:
        raise SceneError(*band_src, f"{f2:g} Hz is not below the Nyquist frequency {0.5 * rate:g} Hz "
                         f"of the {rate:g} Hz control rate")
    force = (opts.input or p.input) == "force"
    if force:
        amplitude = opts.amplitude if opts.amplitude is not None else (p.force_amplitude if own else DEFAULT_FORCE)
        if opts.amplitude is not None and not 0.0 < amplitude <= 1e4:
            raise SceneError("--amplitude", f"{amplitude:g}", "out of range for a clevis force; allowed: "
                             "> 0 and <= 10000 N")
    else:
        amplitude = opts.amplitude if opts.amplitude is not None else (p.amplitude if own else DEFAULT_AMPLITUDE)
        if opts.amplitude is not None and not 0.0 < amplitude < p.value:
            raise SceneError("--amplitude", f"{amplitude:g}", f"out of range; allowed: > 0 and < "
                             f"pressure.value ({p.value:g} Pa)")
    period = max(2, round(rate / f1))  # whole ticks a period: every period samples alike
    f1 = rate / period
    start = p.t0 + p.lead_in
    if opts.duration is not None:
        duration = opts.duration
    else:  # a scene that writes its own excitation sets its own record
        duration = case.sim.duration if own else start + PERIODS / f1
    if (duration - start) * f1 < MIN_PERIODS - 1e-9:
        need = MIN_PERIODS / (duration - start) if duration > start else math.inf
        raise SceneError(*band_src, f"{f1:g} Hz is below {MIN_PERIODS} / (the {duration - start:g} s "
                         f"record after the lead-in) = {need:.3g} Hz: it must hold {MIN_PERIODS} "
                         "periods of 1/F1 (one to settle, two to average); raise F1 or lengthen "
                         "sim.duration")
    excite = {"type": opts.excitation or (p.type if own else "multisine"), "f1_hz": f1, "f2_hz": f2}
    excite.update({"input": "force", "force_amplitude": amplitude} if force
                  else {"input": "pressure", "amplitude": amplitude})
    out = with_overrides(case, pressure=excite, sim={"duration": duration})
    check_case(out, source, key)
    op = operating_point(out)
    if not op.lifts:
        raise SceneError(source, f"{key}.load.m", f"the FAM cannot lift {case.load.m:g} kg at "
                         f"pressure.value = {p.value:g} Pa: there is no operating point")
    if not own and not force and opts.amplitude is None:  # famsim's default: as large as is safe
        out = with_overrides(out, pressure={"amplitude": amplitude * _default_scale(out, op)})
    amp_src = (("--amplitude", f"{amplitude:g}") if opts.amplitude is not None
               else (source, f"{key}.pressure.{'force_amplitude' if force else 'amplitude'}"))
    _check_excursion(out, op, amp_src)
    return out, amp_src


def _default_scale(case: CaseConfig, op: OperatingPoint) -> float:
    """The factor (<= 1) on the default amplitude that keeps its desired motion (linear in the
    amplitude) within half the way from the operating point down to the rope at x = 0 and up to
    the end stop: a light load or a narrow band (a few large lines) gets less than DEFAULT_AMPLITUDE."""
    lo, hi = desired_excursion(case, op)
    half = 0.5 * case.cylinder.stroke - 1e-4
    down, up = op.x - lo, hi - op.x
    return min(1.0, 0.5 * op.x / down if down > 0 else 1.0, 0.5 * (half - op.x) / up if up > 0 else 1.0)


def frf_runs(scene: Scene, case: str | None, sets: dict[str, list],
             opts: FrfOptions) -> list[tuple[CaseConfig, tuple[str, str]]]:
    """The excited cases of a scene (one, or all), with single-valued ``--set`` overrides, each
    with where its amplitude was set; every input error before anything runs."""
    for key, values in sets.items():
        if len(values) != 1:
            raise SceneError("--set", key, "famsim frf takes one value a key (famsim sweep runs several)")
    index = {c.name: i for i, c in enumerate(scene.cases)}
    chosen = dataclasses.replace(scene, cases=(scene.case(case),)) if case else scene
    cases = [c for c, _ in expand(chosen, sets)] if sets else list(chosen.cases)
    return [excited_case(c, opts, scene.source, f"cases[{index[c.name]}]") for c in cases]


@dataclass(frozen=True)
class CaseFrf:
    """One case's estimates, linear predictions and summary."""

    case: CaseConfig
    desired: est.Frf
    emulated: est.Frf
    cell: est.Frf  # x_act against F_cell, as the controller's reading has it
    desired_lin: np.ndarray  # at desired.f
    emulated_lin: np.ndarray
    summary: dict


def _check_excursion(case: CaseConfig, op: OperatingPoint, amp_src: tuple[str, str]) -> None:
    """Refuse, before running, an excitation whose desired motion (linearized) cannot stay in
    the FAM's linear range on the rig: beyond the end stops, or down to the rope at x = 0."""
    lo, hi = desired_excursion(case, op)
    half = 0.5 * case.cylinder.stroke - 1e-4  # where the run reports hit_end_stop
    if max(hi, -lo) >= half:
        raise SceneError(*amp_src, f"the excitation drives the piston into the end stops: the desired "
                         f"motion reaches {1e3 * hi:.1f} mm (linearized), the stroke ends at "
                         f"+-{1e3 * half:.1f} mm; lower the amplitude")
    if lo <= 0.0:
        raise SceneError(*amp_src, f"the excitation slackens the FAM: the desired motion reaches "
                         f"{1e3 * lo:.1f} mm (linearized), below x = 0 where the FAM is a rope; "
                         "lower the amplitude")


def _run(case: CaseConfig, amp_src: tuple[str, str]):
    """Simulate; an emulation that diverges under the excitation says so, one that reaches an
    end stop is refused like an amplitude too large."""
    try:
        rec = Simulation(case).run()
    except DivergenceError as exc:
        raise DivergenceError(f"{exc}; under a {_amplitude(case)} {case.pressure.type} "
                              "excitation (a smaller amplitude keeps the response small)") from None
    if rec.hit_end_stop:
        raise SceneError(*amp_src, f"the excitation drives the piston into the end stops "
                         f"(+-{500 * case.cylinder.stroke:.1f} mm); lower the amplitude")
    return rec


def _amplitude(case: CaseConfig) -> str:
    p = case.pressure
    return f"{p.force_amplitude:g} N clevis-force" if p.force_input else f"{p.amplitude:g} Pa"


def run_case(case: CaseConfig, amp_src: tuple[str, str] = ("--amplitude", "")) -> CaseFrf:
    """Run an excited case (:func:`excited_case`) and estimate its admittances."""
    p, rate = case.pressure, case.controller.rate_hz
    op = operating_point(case)
    rec = _run(case, amp_src)
    seg = est.segments(case)  # whole periods after the lead-in and one settling period
    period, start, band = seg.period, seg.start, seg.band
    n_avg = (len(rec.data) - start) // period
    use = slice(start, start + n_avg * period)
    x_des, x_act, pressure = rec["x_des"], rec["x_act"], rec.pressure
    low = min(x_des[use].min(), x_act[use].min(), rec["x_ref"][use].min())
    if low <= 0.0:
        raise SceneError(*amp_src, "the excitation slackens the FAM (x reaches 0, where it is a rope); "
                         "lower the amplitude")
    args = (rate, period, band)
    ref, felt_des, felt_act = pressure, est.felt_force(case, pressure, x_des), est.felt_force(case, pressure, x_act)
    if p.force_input:  # F_e the reference; the force through the load-cell path, FAM + F_e
        ref = force_ticks(p, 1.0 / rate, len(pressure))  # as the run applied it
        felt_des, felt_act = felt_des + est.applied_force(case, ref), felt_act + est.applied_force(case, ref)
    desired = est.admittance(ref[use], felt_des[use], x_des[use], *args)
    emulated = est.admittance(ref[use], felt_act[use], x_act[use], *args)
    cell = est.admittance(ref[use], rec["F_cell"][use], x_act[use], *args)
    f = desired.f
    y_des, y_emu = desired_admittance(case, f), emulated_admittance(case, f, op)
    valid = desired.adequate & emulated.adequate
    f_t, by = est.transparency_band(f, emulated.h / desired.h, valid)
    fine = np.geomspace(*band, 400)
    f_lin, by_lin = est.transparency_band(fine, emulated_admittance(case, fine, op) / desired_admittance(case, fine))
    checked = desired.coherence > DESIRED_COHERENCE
    d_db, d_deg = est.db_deg(desired.h[checked] / y_des[checked])
    below = valid & (f <= (f_t if f_t is not None else -1.0))
    m_db, _ = est.db_deg(emulated.h[below] / y_emu[below])
    load = case.load
    summary = {
        "name": case.name,
        "load": {"m": load.m, "k": load.k, "zeta": load.zeta, "c": load.c},
        "controller": dataclasses.asdict(case.controller),
        "sensors": dataclasses.asdict(case.sensors),
        "excitation": {"type": p.type, "input": p.input, "value": p.value,
                       "amplitude": p.force_amplitude if p.force_input else p.amplitude,
                       "amplitude_unit": "N" if p.force_input else "Pa", "f1_hz": p.f1_hz,
                       "f2_hz": p.f2_hz, "lead_in": p.lead_in, "periods_averaged": n_avg,
                       "duration": case.sim.duration},
        "operating_point": {"x_m": op.x, "force_n": op.force, "k_fam": op.k_fam},
        "transparency_hz": f_t,
        "transparency_limited_by": by,
        "transparency_hz_linear": f_lin,
        "transparency_linear_limited_by": by_lin,
        "desired_vs_analytic": {"max_abs_db": _max_abs(d_db), "max_abs_deg": _max_abs(d_deg),
                                "lines": int(checked.sum())},
        "emulated_vs_linear_below_band_max_abs_db": _max_abs(m_db),
        "min_coherence": float(min(desired.coherence.min(), emulated.coherence.min())),
        "lines_used": int(valid.sum()),  # estimates good to MAX_RANDOM_ERROR, of
        "lines": len(f),
        "x_act_range_m": [float(x_act[use].min()), float(x_act[use].max())],
        "hit_end_stop": rec.hit_end_stop,
        "sim_time_s": float(rec["t"][-1]),
        "wall_s": rec.wall_s,
    }
    return CaseFrf(case, desired, emulated, cell, y_des, y_emu, summary)


FRF_HEADER = (f"{'case':<10} {'ctrl':<6} {'excitation':<10} {'band (Hz)':>11} "
              f"{'transparency est / linear (Hz)':>31} {'limited by':>11} {'lines used':>11}")


def frf_row(e: dict) -> str:
    """One printed line of a case's summary (under :data:`FRF_HEADER`)."""
    x = e["excitation"]
    hz = ["<band" if v is None else f"{v:.1f}" for v in (e["transparency_hz"], e["transparency_hz_linear"])]
    return (f"{e['name']:<10} {e['controller']['type']:<6} {x['type']:<10} {x['f1_hz']:>5.2f}:{x['f2_hz']:<5g} "
            f"{hz[0]:>15} / {hz[1]:<13} {e['transparency_limited_by']:>11} {e['lines_used']:>6}/{e['lines']:<4}")


def _max_abs(a: np.ndarray) -> float | None:
    return float(np.max(np.abs(a))) if len(a) else None


CSV_COLUMNS = ("case", "controller", "f_hz", "des_mag_db", "des_phase_deg", "des_lin_mag_db",
               "des_lin_phase_deg", "emu_mag_db", "emu_phase_deg", "emu_lin_mag_db", "emu_lin_phase_deg",
               "err_db", "err_deg", "err_lin_db", "err_lin_deg", "coherence_des", "coherence_emu",
               "cell_mag_db", "cell_phase_deg")


def csv_rows(r: CaseFrf) -> list[list]:
    """frf.csv rows of one case, one per excited line."""
    cols = [*est.db_deg(r.desired.h), *est.db_deg(r.desired_lin), *est.db_deg(r.emulated.h), *est.db_deg(r.emulated_lin),
            *est.db_deg(r.emulated.h / r.desired.h), *est.db_deg(r.emulated_lin / r.desired_lin),
            r.desired.coherence, r.emulated.coherence, *est.db_deg(r.cell.h)]
    return [[r.case.name, r.case.controller.type, f"{f:.6g}", *(f"{c[i]:.6g}" for c in cols)]
            for i, f in enumerate(r.desired.f)]


def run_frf(runs: list[tuple[CaseConfig, tuple[str, str]]], out: Path, scene_name: str, source: str,
            on_case: Callable[[dict], None] | None = None, figures: bool = True) -> list[CaseFrf]:
    """Run excited cases, each with where its amplitude came from (for an error about it), and
    write ``out`` by the output-folder rule of famsim run (famsim.apps.outputs): frf.csv, summary.json, <case>_bode.png and transparency.png."""
    out = Path(out)
    with staged(out, Mark("frf", scene_name, tuple(case.name for case, _ in runs))) as tmp, writing(out):
        results, rows = [], []
        for case, amp_src in runs:
            r = run_case(case, amp_src)
            results.append(r)
            rows += csv_rows(r)
            if figures:
                bode_figure([r], tmp / f"{case.name}_bode.png")
            if on_case:
                on_case(r.summary)
        with open(tmp / "frf.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(CSV_COLUMNS)
            w.writerows(rows)
        summary = json_safe({"scene": scene_name, "source": source,
                             "tolerance": {"db": est.TOL_DB, "deg": est.TOL_DEG,
                                           "max_random_error": est.MAX_RANDOM_ERROR},
                             "cases": [r.summary for r in results]})
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if figures:
            transparency_figure(results, scene_name, tmp / "transparency.png")
    return results


# ----------------------------------------------------------------------------- figures


def _bode(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|h| in dB re 1 m/N and its phase in degrees, unwrapped along frequency."""
    return 20.0 * np.log10(np.abs(h)), np.degrees(np.unwrap(np.angle(h)))


_COLORS = ("tab:red", "tab:purple", "tab:orange", "tab:cyan")


def bode_figure(results: list[CaseFrf], path: Path, title: str | None = None) -> None:
    """Bode plot of the desired admittance (of the first result) and each result's emulated one
    (estimates as dots, linear predictions as lines), emulated / desired against the 1 dB / 10
    degree tolerance with each transparency band (estimate --, model ··), and the coherence."""
    first = results[0]
    f = first.desired.f
    fine = np.geomspace(f[0], f[-1], 400)
    fig = Figure(figsize=(11, 8))
    grid = fig.add_gridspec(3, 2, height_ratios=[3, 3, 1.5])
    a_mag, a_err_db = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    a_ph, a_err_deg = fig.add_subplot(grid[1, 0], sharex=a_mag), fig.add_subplot(grid[1, 1], sharex=a_mag)
    a_coh = fig.add_subplot(grid[2, :], sharex=a_mag)
    des_l = desired_admittance(first.case, fine)
    curves = [(first.desired.h, des_l, "0.2", "desired", "1/(ms²+cs+k)")]
    a_coh.plot(f, first.desired.coherence, "o", ms=2.5, color="0.2", label="desired")
    for r, color in zip(results, _COLORS, strict=False):
        label = f"emulated, {r.case.controller.type}" if len(results) > 1 else "emulated"
        emu_l = emulated_admittance(r.case, fine, operating_point(r.case))
        curves.append((r.emulated.h, emu_l, color, label, "linear loop model"))
        (e_db, e_deg), (l_db, l_deg) = est.db_deg(r.emulated.h / r.desired.h), est.db_deg(emu_l / des_l)
        a_err_db.plot(f, e_db, "o", ms=3, color=color, label=f"{label}: estimate")
        a_err_db.plot(fine, l_db, "-", color=color, lw=1.1, alpha=0.7, label=f"{label}: linear loop model")
        a_err_deg.plot(f, e_deg, "o", ms=3, color=color)
        a_err_deg.plot(fine, l_deg, "-", color=color, lw=1.1, alpha=0.7)
        a_coh.plot(f, r.emulated.coherence, "o", ms=2.5, color=color, label=label)
        for ax in (a_mag, a_ph, a_err_db, a_err_deg, a_coh):
            for key, ls in (("transparency_hz", "--"), ("transparency_hz_linear", ":")):
                if r.summary[key] is not None:
                    ax.axvline(r.summary[key], color=color, lw=0.9, ls=ls)
    for h, lin, color, label, model in curves:
        (mag, ph), (mag_l, ph_l) = _bode(h), _bode(lin)
        a_mag.plot(f, mag, "o", ms=3, color=color, label=f"{label}: estimate")
        a_mag.plot(fine, mag_l, "-", lw=1.1, color=color, alpha=0.7, label=f"{label}: {model}")
        a_ph.plot(f, ph, "o", ms=3, color=color)
        a_ph.plot(fine, ph_l, "-", lw=1.1, color=color, alpha=0.7)
    for ax, tol in ((a_err_db, est.TOL_DB), (a_err_deg, est.TOL_DEG)):
        ax.axhspan(-tol, tol, color="tab:green", alpha=0.12, lw=0)
        ax.set_ylim(-4 * tol, 4 * tol)
    a_coh.axhline(est.min_coherence(first.emulated.averages), color="k", lw=0.7, ls=":")
    a_coh.set_ylim(min(0.85, min(float(np.min(r.emulated.coherence)) for r in results) - 0.02), 1.005)
    for ax in (a_mag, a_ph, a_err_db, a_err_deg, a_coh):
        ax.set_xscale("log")
        ax.grid(alpha=0.3, which="both")
    for ax, label in ((a_mag, "|X/F| (dB re 1 m/N)"), (a_ph, "phase (deg)"), (a_err_db, "emulated / desired (dB)"),
                      (a_err_deg, "emulated / desired (deg)"), (a_coh, "coherence")):
        ax.set_ylabel(label)
    for ax in (a_mag, a_err_db, a_coh):
        ax.legend(fontsize=7, loc="lower left")
    for ax in (a_ph, a_err_deg, a_coh):
        ax.set_xlabel("f (Hz)")
    bands = "; ".join(f"{r.case.controller.type} {_hz(r.summary['transparency_hz'])} (model "
                      f"{_hz(r.summary['transparency_hz_linear'])})" for r in results)
    a_coh.set_title(f"transparency band, ±{est.TOL_DB:g} dB and ±{est.TOL_DEG:g}° (estimate --, linear model ··): "
                    f"{bands}", fontsize=9)
    what = "clevis-force" if first.case.pressure.force_input else "pressure"
    fig.suptitle(title or f"{load_title(first.case)}: admittance the FAM feels, "
                 f"{first.case.pressure.type} {what} excitation", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def _hz(v: float | None) -> str:
    return "below the band" if v is None else f"{v:.1f} Hz"


def transparency_figure(results: list[CaseFrf], scene: str, path: Path) -> None:
    """Each case's transparency band: estimate beside the linear model."""
    names = [f"{r.case.name}\n{r.case.controller.type}" for r in results]
    x = np.arange(len(results))
    fig = Figure(figsize=(max(5.0, 0.8 * len(results) + 2), 3.6))
    ax = fig.subplots()
    for dx, key, color, label in ((-0.2, "transparency_hz", "tab:red", "estimate"),
                                  (0.2, "transparency_hz_linear", "tab:blue", "linear loop model")):
        ax.bar(x + dx, [r.summary[key] or 0.0 for r in results], 0.38, color=color, label=label)
    ax.set_xticks(x, names, fontsize=7)
    ax.set_ylabel("transparency band (Hz)")
    ax.set_title(f"{scene}: highest f within ±{est.TOL_DB:g} dB, ±{est.TOL_DEG:g}° of the desired admittance",
                 fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=100)

