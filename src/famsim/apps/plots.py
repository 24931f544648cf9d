"""Figures of recorded runs (matplotlib, headless). Reads recorded arrays only.

Figures are plain :class:`~matplotlib.figure.Figure` objects, drawn by Agg when saved, with no
pyplot figure manager to create and close; layouts are fixed fractions of the figure rather than
``tight_layout`` (which measured every tick label of a 3 x 3 overview twice), and a trace longer
than a figure has pixels is drawn from its envelope (:func:`thin`), so that a long run's figure
costs no more time or memory than a short one's and looks the same. The main job's figures are
drawn where their cases ran: each process makes the case figure's and the overview panel's
artists once and gives them each case's data (making axes and ticks is 40 % of a new figure's
time), and the overview is its cases' panels, drawn as pixels there, put side by side.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.image import imsave
from matplotlib.lines import Line2D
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
    """What a position panel draws of a case: its thinned positions and where its time axis ends."""

    title: str
    nrmse: float
    t: np.ndarray
    x_des: np.ndarray
    x_act: np.ndarray
    end: float


def trace(rec: Record, title: str, nrmse: float) -> Trace:
    t, x_des, x_act = thin(rec["t"], rec["x_des"], rec["x_act"])
    return Trace(title, nrmse, t, x_des, x_act, fitted_end(rec))


_PNG = {"compress_level": 3}  # half the encoding time of zlib's default 6, for files 4 % larger


def _save(fig: Figure, path: Path, dpi: int) -> None:
    fig.savefig(path, dpi=dpi, pil_kwargs=_PNG)


def _position_lines(ax) -> tuple:
    """Desired and actual position lines (no data yet), with the axes' labels and grid."""
    des, = ax.plot([], [], **_DES)
    act, = ax.plot([], [], **_ACT)
    ax.set_ylabel("x, FAM contraction (mm)")
    ax.grid(alpha=0.3)
    return des, act


def _show(ax, lines: Sequence, xs: Sequence[np.ndarray], ys: Sequence[np.ndarray], end: float) -> None:
    """``lines`` at new data, the time axis to ``end`` and the other one scaled to the data."""
    for line, x, y in zip(lines, xs, ys, strict=True):
        line.set_data(x, y)
    ax.set_xlim(float(xs[0][0]), end)
    ax.relim()
    ax.autoscale_view(scalex=False)


class _CaseFigure:
    """The case figure's artists, made once in a thread (:func:`_template`) and given each case's
    data: making the axes and their ticks is 40 % of a new figure's drawing time."""

    def __init__(self) -> None:
        self.fig = Figure(figsize=(7, 5.4))
        self.ax, self.ax_err = self.fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
        self.fig.subplots_adjust(left=0.11, right=0.97, top=0.87, bottom=0.1, hspace=0.08)
        self.lines = [*_position_lines(self.ax), self.ax.plot([], [], **_REF)[0]]
        self.title = self.fig.suptitle("", fontsize=10)
        self.ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, frameon=False)
        self.err, = self.ax_err.plot([], [], color="tab:red", lw=1.0)
        self.ax_err.set_ylabel("error (mm)")  # the axis is too short for the whole name: it goes inside
        self.ax_err.text(0.995, 0.92, _ERR_LABEL, transform=self.ax_err.transAxes, ha="right", va="top",
                         fontsize=8)
        self.ax_err.set_xlabel("t (s)")
        self.ax_err.grid(alpha=0.3)

    def draw(self, rec: Record, tr: Trace, path: Path) -> None:
        t_ref, x_ref = thin(rec["t"], 1e3 * rec["x_ref"])
        _show(self.ax, self.lines, (tr.t, tr.t, t_ref), (1e3 * tr.x_des, 1e3 * tr.x_act, x_ref), tr.end)
        t_err, err = thin(rec["t"], 1e3 * (rec["x_act"] - rec["x_des"]))
        _show(self.ax_err, [self.err], [t_err], [err], tr.end)
        self.title.set_text(f"{tr.title}   NRMSE {100 * tr.nrmse:.2f} %")
        _save(self.fig, path, 110)


@functools.cache
def _template(kind: type, thread: int):
    """The artists of a figure ``kind`` for the thread ``thread``: each thread draws on its own."""
    return kind()


def case_figure(rec: Record, tr: Trace, path: Path) -> None:
    """Desired vs. actual position (as the seed's Fig. 4-6; ``tr`` the record's :func:`trace`),
    with the error below; the legend above the traces, the time axis fitted to the response."""
    _template(_CaseFigure, threading.get_ident()).draw(rec, tr, path)


TILE_IN = (4.4, 3.0)
"""Width and height (inches) of one case's panel of the overview."""
_TILE_DPI = 100
_HEADER_IN = 0.6  # the overview's title and legend, above the panels


def _pixels(fig: Figure) -> np.ndarray:
    """``fig`` drawn, as RGBA pixels."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


class _Tile:
    """One overview panel, drawn where its case ran (the workers share the overview's drawing),
    its artists made once in a thread as the case figure's are."""

    def __init__(self) -> None:
        w, h = TILE_IN
        self.fig = Figure(figsize=TILE_IN, dpi=_TILE_DPI)
        self.ax = self.fig.add_axes((0.75 / w, 0.5 / h, 1 - 0.98 / w, 1 - 1.125 / h))
        self.lines = _position_lines(self.ax)
        self.ax.set_xlabel("t (s)")

    def draw(self, tr: Trace) -> np.ndarray:
        _show(self.ax, self.lines, (tr.t, tr.t), (1e3 * tr.x_des, 1e3 * tr.x_act), tr.end)
        self.ax.set_title(f"{tr.title}\nNRMSE {100 * tr.nrmse:.2f} %", fontsize=9)
        return _pixels(self.fig)


def overview_tile(tr: Trace) -> np.ndarray:
    """A case's panel of the overview figure (``tr`` its record's :func:`trace`), as RGBA pixels
    (small enough to come back from a worker process)."""
    return _template(_Tile, threading.get_ident()).draw(tr)


def overview_figure(tiles: Sequence[np.ndarray], scene: str, path: Path) -> None:
    """Grid of desired vs. actual (:func:`overview_tile`), three cases a row (Table 1: one row per
    mass), each time axis fitted to its response, under a title and one legend for all."""
    cols = min(3, len(tiles))
    rows = math.ceil(len(tiles) / cols)
    th, tw = tiles[0].shape[:2]
    grid = np.full((rows * th, cols * tw, 4), 255, dtype=np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        grid[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = tile
    head = Figure(figsize=(cols * tw / _TILE_DPI, _HEADER_IN), dpi=_TILE_DPI)
    head.text(0.5, 1 - 0.19 / _HEADER_IN, f"{scene}: desired vs. emulated FAM contraction", ha="center",
              va="top", fontsize=11)
    handles = [Line2D([], [], **_DES), Line2D([], [], **_ACT)]
    head.legend(handles, [h.get_label() for h in handles], loc="upper center",
                bbox_to_anchor=(0.5, 1 - 0.35 / _HEADER_IN), ncol=2, fontsize=8, frameon=False)
    imsave(path, np.concatenate([_pixels(head), grid]), pil_kwargs=_PNG)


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
    _save(fig, path, 100)
