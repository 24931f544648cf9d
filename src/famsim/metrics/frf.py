"""Frequency responses estimated from a recorded run (docs/model.md §9.1). Reads arrays only.

The admittance X/F is estimated with the excitation (the pressure P, or the external clevis
force F_e of ``pressure.input: force``: P below stands for either) as the reference signal:
``H = H1(P -> X) / H1(P -> F) = S_PX / S_PF`` (Welch cross-spectra, scipy.signal). The FAM force
is not an exogenous input (it depends on x through the FAM's stiffness), so the plain
``S_FX / S_FF`` would be biased by anything that moves x without passing through F; referencing
both to P is not. With a periodic excitation and segments of whole periods (a boxcar window,
no overlap), each excited line is free of leakage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from famsim.config.scene import CaseConfig
from famsim.model.build import is_limb
from famsim.model.parameters import fam_vector
from famsim.physics import fam

TOL_DB = 1.0  # transparency: |20 log10 |Y_emu / Y_des|| within this
TOL_DEG = 10.0  # and |arg(Y_emu / Y_des)| within this
MAX_RANDOM_ERROR = 0.03  # a line is used when its estimate scatters by less (~0.25 dB, 1.7 degrees)


def felt_force(case: CaseConfig, pressure: np.ndarray, x: np.ndarray,
               prm: np.ndarray | None = None) -> np.ndarray:
    """The FAM force at each tick as the dynamics feel it (N), from the record through the
    FAM model (famsim.physics.fam) at contraction x; ``prm``: the case's ``fam_vector``, if the
    caller keeps it (it costs more than a few thousand ticks' forces).

    The pressure is held per tick and steps at each tick time t_k. The semi-implicit Euler step
    applies a force change half a physics step h early (x_(n+1) gains the full h^2 F_n / m), so
    the force the sampled dynamics respond to at t_k is the blend
    ``w F(P_k, x_k) + (1 - w) F(P_(k-1), x_k)``, w = (1 + h/T) / 2; taking F(P_k) alone would
    lead by (T - h)/2, about 1.4 degrees at 10 Hz.
    """
    prm, l0 = fam_vector(case) if prm is None else prm, case.fam.L0
    w = 0.5 * (1.0 + case.sim.timestep * case.controller.rate_hz)
    previous = np.concatenate([pressure[:1], pressure[:-1]])
    now = np.array([fam.fam_force(p, xi / l0, prm) for p, xi in zip(pressure, x, strict=True)])
    before = np.array([fam.fam_force(p, xi / l0, prm) for p, xi in zip(previous, x, strict=True)])
    return w * now + (1.0 - w) * before


def applied_force(case: CaseConfig, force: np.ndarray) -> np.ndarray:
    """An external force held per tick (``pressure.input: force``) as the dynamics feel it at
    each tick: ``w F_k + (1 - w) F_(k-1)``, the blend of :func:`felt_force` for the same reason."""
    w = 0.5 * (1.0 + case.sim.timestep * case.controller.rate_hz)
    return w * force + (1.0 - w) * np.concatenate([force[:1], force[:-1]])


def min_coherence(averages: int) -> float:
    """The coherence a line needs for a normalized random error of the estimate of at most
    MAX_RANDOM_ERROR over ``averages`` segments: sqrt((1 - g2) / (2 n g2)) (Bendat & Piersol's
    for H1, applied to the lesser coherence of the two spectra referenced to P)."""
    return 1.0 / (1.0 + 2.0 * averages * MAX_RANDOM_ERROR**2)


@dataclass(frozen=True)
class Frf:
    """An estimated frequency response at the excited lines."""

    f: np.ndarray  # Hz
    h: np.ndarray  # complex, output per input
    coherence: np.ndarray  # the lesser of P's coherence with F and with X, per line
    averages: int  # segments averaged

    @property
    def adequate(self) -> np.ndarray:
        """Lines whose estimate is good to MAX_RANDOM_ERROR (:func:`min_coherence`)."""
        return self.coherence >= min_coherence(self.averages)


def admittance(p: np.ndarray, force: np.ndarray, x: np.ndarray, fs: float, period: int,
               band: tuple[float, float]) -> Frf:
    """X/F at the lines of ``band`` (Hz) from records sampled at ``fs``, in Welch segments of
    ``period`` samples (whole periods of the excitation: boxcar, no overlap, mean removed)."""
    opts = {"fs": fs, "window": "boxcar", "nperseg": period, "noverlap": 0, "detrend": "constant"}
    with np.errstate(divide="ignore", invalid="ignore"):  # an unexcited line: no estimate there
        f, s_pf = signal.csd(p, force, **opts)
        _, s_px = signal.csd(p, x, **opts)
        # the coherences as scipy.signal.coherence computes them, from the spectra at hand (it
        # would recompute the cross-spectra, and P's twice: the live view estimates every 2 s)
        _, s_pp = signal.welch(p, **opts)
        _, s_ff = signal.welch(force, **opts)
        _, s_xx = signal.welch(x, **opts)
        c_pf = np.abs(s_pf) ** 2 / s_pp / s_ff
        c_px = np.abs(s_px) ** 2 / s_pp / s_xx
        h = s_px / s_pf
    lines = (f >= band[0] * (1 - 1e-9)) & (f <= band[1] * (1 + 1e-9))
    coherence = np.nan_to_num(np.minimum(c_pf, c_px), nan=0.0)
    return Frf(f[lines], h[lines], coherence[lines], len(p) // period)


def db_deg(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude (dB) and phase (degrees, wrapped to +-180) of a complex response."""
    return 20.0 * np.log10(np.abs(h)), np.degrees(np.angle(h))


def transparency_band(f: np.ndarray, ratio: np.ndarray, valid: np.ndarray | None = None,
                      tol_db: float = TOL_DB, tol_deg: float = TOL_DEG) -> tuple[float | None, str]:
    """The highest frequency below which Y_emu / Y_des stays within ``tol_db`` and ``tol_deg``
    on every ``valid`` line, interpolated linearly to where the first violation crosses its
    tolerance; and what ends it: ``magnitude``, ``phase``, ``band`` (never left: the band's top)
    or ``coherence`` (never left up to the last valid line, below the top). None if the lowest
    valid line already violates, or without a valid line (``coherence``)."""
    keep = np.ones(len(f), bool) if valid is None else np.asarray(valid, bool)
    f, (db, deg) = f[keep], db_deg(ratio[keep])
    if not len(f):
        return None, "coherence"
    excess = np.stack([np.abs(db) / tol_db, np.abs(deg) / tol_deg])  # > 1: out of tolerance
    bad = np.flatnonzero((excess > 1.0).any(axis=0))
    if not len(bad):  # within tolerance on every line used: up to the band's top, or the last good line
        return float(f[-1]), "band" if keep[-1] else "coherence"
    i = int(bad[0])
    which = ("magnitude", "phase")[int(np.argmax(excess[:, i]))]
    if i == 0:
        return None, which
    crossings = []
    for row, name in zip(excess, ("magnitude", "phase"), strict=True):
        if row[i] > 1.0:
            frac = (1.0 - row[i - 1]) / (row[i] - row[i - 1])
            crossings.append((f[i - 1] + frac * (f[i] - f[i - 1]), name))
    f_t, which = min(crossings)
    return float(f_t), which


SINE_SEGMENT_S = 2.0  # s: a sine input is cut into whole cycles spanning at least this


@dataclass(frozen=True)
class Segments:
    """How a record of this input is cut for the estimate: Welch segments of ``period`` ticks
    from tick ``start`` on (after the lead-in and a settling period), lines in ``band`` (Hz)."""

    period: int
    start: int
    band: tuple[float, float]


def segments(case: CaseConfig) -> Segments | str:
    """How ``case``'s pressure input is cut for an estimate (famsim frf and the view's Bode panel
    alike), or why it cannot be."""
    if is_limb(case) or case.bundle.mu_fams or case.task.type != "none":
        return "for a mass-spring-damper load on the single FAM, without a task"
    p, rate = case.pressure, case.controller.rate_hz
    if p.excitation:
        period = max(2, round(rate / p.f1_hz))
        return Segments(period, round((p.t0 + p.lead_in) * rate) + period, (rate / period, p.f2_hz))
    if p.type == "sine" and p.amplitude > 0.0:  # one line, at the sine's frequency
        cycle = max(2, round(rate / p.frequency_hz))
        # segments of whole cycles over SINE_SEGMENT_S at least: the sine's line well above the
        # segment's first, into which the drift after the sine's start (a step of value) leaks
        period = cycle * math.ceil(SINE_SEGMENT_S * rate / cycle)
        line = rate / cycle
        return Segments(period, round(p.t0 * rate) + period, (line, line))
    return (f"needs a periodic pressure input (sine, chirp, multisine or steps); this one is "
            f"{'a sine of no amplitude' if p.type == 'sine' else 'a ' + p.type}")
