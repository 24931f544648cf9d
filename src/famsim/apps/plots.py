"""Figures of recorded runs (matplotlib, headless). Reads recorded arrays only.

Figures are plain :class:`~matplotlib.figure.Figure` objects, drawn by Agg when saved, with no
pyplot figure manager to create and close; layouts are fixed fractions of the figure rather than
``tight_layout`` (which measured every tick label of a 3 x 3 overview twice: half its drawing
time), and a trace longer than a figure has pixels is drawn from its envelope (:func:`thin`), so that a long run's figure costs no more time
or memory than a short one's and looks the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from famsim.records import Record

# Line styles of MUs 1, 2, 3, ...: wide to thin, so that a line drawn over another leaves it seen
_MU_STYLES = (dict(lw=3.2, ls="-", alpha=0.55), dict(lw=2.0, ls="--"), dict(lw=1.2, ls=":"),
              dict(lw=1.0, ls="-."))

_DES = dict(color="0.15", lw=1.6, label="desired (direct coupling)")
_ACT = dict(color="tab:red", lw=1.2, ls="--", label="actual (emulated, piston)")
_REF = dict(color="tab:blue", lw=0.8, alpha=0.7, label="x_ref (emulated load)")
_ERR_LABEL = "x_act \u2212 x_des"


def _settled(t: np.ndarray, x: np.ndarray) -> float | None:
    """When x last leaves 2 % of its final value's scale, or None if it never moves."""
    final = float(np.mean(x[-max(10, len(x) // 50):]))
    scale = abs(final) or float(np.max(np.abs(x)))
    if scale == 0.0:
        return None
    outside = np.flatnonzero(np.abs(x - final) > 0.02 * scale)
    return float(t[outside[-1]]) if outside.size else float(t[0])


def fitted_end(rec: Record) -> float:
    """The end of a figure's time axis: 1.5 x the later settling time of x_des and x_act (the
    whole run for one that never settles, a sine), at least 0.1 s."""
    t = rec["t"]
    times = [s for s in (_settled(t, rec["x_des"]), _settled(t, rec["x_act"])) if s is not None]
    if not times:
        return float(t[-1])
    return float(min(t[-1], max(1.5 * max(times), 0.1)))


THIN_POINTS = 2000
"""Buckets a trace is thinned to (each keeps its minimum and maximum): more than a figure's width
in pixels at the sizes here."""


def thin(t: np.ndarray, *ys: np.ndarray, n: int = THIN_POINTS) -> tuple[np.ndarray, ...]:
    """``t`` and each of ``ys`` at the samples that draw the same lines at ``n`` pixels' width: in
    each of ``n`` equal buckets of samples, its first and the lowest and highest of every trace (so
    peaks, steps and the envelope of fast oscillation survive), and the samples past the last
    bucket. Short traces come back as they are."""
    if len(t) <= 4 * n:
        return (t, *ys)
    b = len(t) // n
    starts = np.arange(n) * b
    keep = [starts, np.arange(n * b, len(t)), [len(t) - 1]]
    for y in ys:
        blocks = y[:n * b].reshape(n, b)
        keep += [starts + np.argmin(blocks, axis=1), starts + np.argmax(blocks, axis=1)]
    idx = np.unique(np.concatenate(keep))
    return (t[idx], *(y[idx] for y in ys))


@dataclass(frozen=True)
class Trace:
    """What the overview draws of a case: its thinned positions and where its time axis ends (small
    enough to come back from a worker process)."""

    title: str
    nrmse: float
    t: np.ndarray
    x_des: np.ndarray
    x_act: np.ndarray
    end: float


def trace(rec: Record, title: str, nrmse: float) -> Trace:
    t, x_des, x_act = thin(rec["t"], rec["x_des"], rec["x_act"])
    return Trace(title, nrmse, t, x_des, x_act, fitted_end(rec))


def _position_axes(ax, tr: Trace) -> None:
    ax.plot(tr.t, 1e3 * tr.x_des, **_DES)
    ax.plot(tr.t, 1e3 * tr.x_act, **_ACT)
    ax.set_title(f"{tr.title}\nNRMSE {100 * tr.nrmse:.2f} %", fontsize=9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("x, FAM contraction (mm)")
    ax.set_xlim(float(tr.t[0]), tr.end)
    ax.grid(alpha=0.3)


def case_figure(rec: Record, title: str, nrmse: float, path: Path) -> None:
    """Desired vs. actual position (as the seed's Fig. 4-6), with the error below; the legend
    above the traces, the time axis fitted to the response."""
    fig = Figure(figsize=(7, 5.4))
    ax, ax_err = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    fig.subplots_adjust(left=0.11, right=0.97, top=0.87, bottom=0.1, hspace=0.08)
    _position_axes(ax, trace(rec, title, nrmse))
    ax.plot(*thin(rec["t"], 1e3 * rec["x_ref"]), **_REF)
    ax.set_title("")
    fig.suptitle(f"{title}   NRMSE {100 * nrmse:.2f} %", fontsize=10)
    ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, frameon=False)
    ax.set_xlabel("")
    ax_err.plot(*thin(rec["t"], 1e3 * (rec["x_act"] - rec["x_des"])), color="tab:red", lw=1.0)
    ax_err.set_ylabel("error (mm)")  # the axis is too short for the whole name: it goes inside
    ax_err.text(0.995, 0.92, _ERR_LABEL, transform=ax_err.transAxes, ha="right", va="top", fontsize=8)
    ax_err.set_xlabel("t (s)")
    ax_err.grid(alpha=0.3)
    fig.savefig(path, dpi=110)


def overview_figure(items: Sequence[Trace], scene: str, path: Path) -> None:
    """Grid of desired vs. actual, three cases a row (Table 1: one row per mass), each time axis
    fitted to its response, one legend for all."""
    n = len(items)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    height = 3.0 * rows + 0.5
    fig = Figure(figsize=(4.4 * cols, height))
    axes = fig.subplots(rows, cols, squeeze=False)
    # fixed margins in inches: title and legend above, axis labels left and below
    fig.subplots_adjust(left=0.75 / (4.4 * cols), right=1 - 0.15 / (4.4 * cols), top=1 - 1.05 / height,
                        bottom=0.5 / height, wspace=0.3, hspace=0.62 * rows / max(rows, 1))
    for ax, tr in zip(axes.flat, items, strict=False):
        _position_axes(ax, tr)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.suptitle(f"{scene}: desired vs. emulated FAM contraction", fontsize=11)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 1.0 - 0.35 / height),
               ncol=2, fontsize=8, frameon=False)
    fig.savefig(path, dpi=100)


def bundle_figure(rec: Record, title: str, energy: dict | None, path: Path) -> None:
    """A bundle's motor units: their pressures, how many are recruited, and where the energy went."""
    t = rec["t"]
    rows = 3 if energy else 2
    fig = Figure(figsize=(7, 2.4 * rows + 0.6))
    axes = fig.subplots(rows, 1)
    ax = axes[0]
    n_mu = rec.mu_pressure.shape[1]
    for j in range(n_mu):  # MUs often share a pressure (all at once, or 0 unrecruited): a style each
        style = _MU_STYLES[j % len(_MU_STYLES)]
        ax.plot(t, 1e-3 * rec.mu_pressure[:, j], label=f"MU {j + 1}", **style)
    ax.set_ylabel("MU pressure (kPa)")
    ax.legend(fontsize=7, ncol=n_mu, loc="lower left", bbox_to_anchor=(0.0, 1.0), frameon=False)
    ax.set_title(title, fontsize=9, pad=18)
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3)
    ax = axes[1]
    if rec.active_mus is not None:
        ax.step(t, rec.active_mus, where="post", color="k")
        ax.set_ylabel("MUs recruited")
        ax.set_ylim(-0.2, n_mu + 0.2)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    else:
        ax.plot(t, 1e3 * rec["x_act"], color="tab:red")
        ax.set_ylabel("x_act (mm)")
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3)
    if energy:
        ax = axes[2]
        b = energy["bundle"]
        keys = ("supplied", "throttling", "exhaust", "mismatch", "mech_work_positive")
        ax.bar([k.replace("_", " ") for k in keys], [b[k] for k in keys],
               color=["0.3", "tab:orange", "tab:purple", "tab:gray", "tab:green"])
        ax.set_ylabel("energy (J)")
        ax.set_title(f"efficiency {100 * b['efficiency']:.1f} % (positive mechanical work / supplied)",
                     fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
