"""The end of a sweep: its best runs by one metric, printed, and that metric drawn over the swept
keys (a line for one key, a heat map for two; with more, the best over the rest for the first
two), one panel per case, into the sweep folder.

Any metric of ``famsim.config.expect.METRICS`` ranks, read from each run's stored summary;
``METRIC`` ranks smallest first, ``METRIC:max`` largest first. A run that diverged or left the
metric undefined ranks last and is drawn as a cross.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from famsim.config.expect import METRICS
from famsim.config.scene import CaseConfig
from famsim.errors import SceneError
from famsim.metrics.expect import metric_value

DEFAULT = "emulation.nrmse"


@dataclass(frozen=True)
class Rank:
    """A metric and which way is better."""

    metric: str
    largest: bool = False

    @classmethod
    def parse(cls, text: str | None, source: str = "--rank") -> Rank:
        name, _, way = (text or DEFAULT).partition(":")
        if name not in METRICS:
            raise SceneError(source, name, "unknown metric; allowed: " + ", ".join(METRICS))
        if way not in ("", "min", "max"):
            raise SceneError(source, text, "expected METRIC, METRIC:min or METRIC:max")
        return cls(name, way == "max")

    def value(self, entry: dict) -> float | None:
        return metric_value(entry, self.metric)[0] if entry.get("status", "ok") == "ok" else None

    def order(self, done: Sequence[tuple[CaseConfig, dict, dict]]) -> list[tuple[CaseConfig, dict, dict]]:
        """Best first; runs without a value last, in their order."""
        def key(item):
            v = self.value(item[2])
            return (v is None, 0.0 if v is None else (-v if self.largest else v))

        return sorted(done, key=key)


def best_lines(done: Sequence[tuple[CaseConfig, dict, dict]], rank: Rank, most: int = 5) -> str:
    """The ``most`` best runs, one line each: rank, case, swept values, the metric."""
    ordered = rank.order(done)
    valued = [item for item in ordered if rank.value(item[2]) is not None]
    way = "largest" if rank.largest else "smallest"
    lines = [f"best {min(most, len(valued))} of {len(done)} runs by {rank.metric} ({way} first):"]
    for i, (case, values, entry) in enumerate(valued[:most], 1):
        swept = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items())
        lines.append(f"  {i}. {case.name} [{swept}]  {rank.metric} = {rank.value(entry):.4g}")
    if len(valued) < len(done):
        n = len(done) - len(valued)
        lines.append(f"  ({n} run{'s' * (n != 1)} without a value: diverged or undefined)")
    return "\n".join(lines)


def _axis(values: list) -> list:
    """A swept key's distinct values in order (numbers sorted, words as given)."""
    distinct = list(dict.fromkeys(values))
    return sorted(distinct) if all(isinstance(v, (int, float)) and v is not None for v in distinct) else distinct


def _label(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _best(cells: list[float | None], largest: bool) -> float | None:
    vals = [v for v in cells if v is not None]
    return (max(vals) if largest else min(vals)) if vals else None


def figure(done: Sequence[tuple[CaseConfig, dict, dict]], keys: Sequence[str], rank: Rank, path: Path) -> None:
    """The ranked metric over the swept keys, a panel per case (see the module's docstring)."""
    cases = list(dict.fromkeys(c.name for c, _, _ in done))
    cols = min(3, len(cases))
    rows = math.ceil(len(cases) / cols)
    two = len(keys) >= 2
    nx = len({str(v[keys[0]]) for _, v, _ in done})
    ny = len({str(v[keys[1]]) for _, v, _ in done}) if two else 0
    # a panel grows with its grid, so that the numbers in the cells stay readable
    width, height = (max(5.2, 0.62 * nx + 2.6), max(4.2, 0.42 * ny + 1.8)) if two else (5.2, 3.4)
    fig = Figure(figsize=(width * cols, height * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    positive = [v for v in (rank.value(e) for _, _, e in done) if v is not None and v > 0]
    logscale = bool(positive) and len(positive) == len([1 for _, _, e in done if rank.value(e) is not None]) \
        and max(positive) > 20 * min(positive)
    for ax, name in zip(axes.flat, cases, strict=False):
        mine = [(values, rank.value(e)) for c, values, e in done if c.name == name]
        xs = _axis([v[keys[0]] for v, _ in mine])
        if not two:
            ys = [_best([val for v, val in mine if v[keys[0]] == x], rank.largest) for x in xs]
            pos = xs if all(isinstance(x, (int, float)) for x in xs) else list(range(len(xs)))
            ax.plot(pos, [np.nan if y is None else y for y in ys], "o-", color="tab:blue")
            for p, y in zip(pos, ys, strict=True):
                if y is None:
                    ax.plot(p, ax.get_ylim()[0], "kx", ms=8)
            if pos is not xs:
                ax.set_xticks(pos, [_label(x) for x in xs])
            ax.set_xlabel(keys[0])
            ax.set_ylabel(rank.metric)
            if logscale:
                ax.set_yscale("log")
            ax.grid(alpha=0.3)
        else:
            ys = _axis([v[keys[1]] for v, _ in mine])
            grid = np.full((len(ys), len(xs)), np.nan)
            for i, y in enumerate(ys):
                for j, x in enumerate(xs):
                    best = _best([val for v, val in mine if v[keys[0]] == x and v[keys[1]] == y], rank.largest)
                    grid[i, j] = np.nan if best is None else best
            finite = grid[np.isfinite(grid)]
            norm = (LogNorm(finite.min(), finite.max()) if logscale and finite.size
                    else Normalize(*(finite.min(), finite.max()) if finite.size else (0, 1)))
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis" if rank.largest else "viridis_r",
                           norm=norm)
            if len(xs) * len(ys) <= 144:  # numbers in the cells while they stay readable
                for i in range(len(ys)):
                    for j in range(len(xs)):
                        v = grid[i, j]
                        ax.text(j, i, "x" if np.isnan(v) else f"{v:.2g}", ha="center", va="center", fontsize=7,
                                color="k" if np.isnan(v) or im.norm(v) < 0.5 else "w")
            ax.set_xticks(range(len(xs)), [_label(x) for x in xs], rotation=45 if len(xs) > 6 else 0)
            ax.set_yticks(range(len(ys)), [_label(y) for y in ys])
            ax.set_xlabel(keys[0])
            ax.set_ylabel(keys[1])
            fig.colorbar(im, ax=ax, label=rank.metric)
        ax.set_title(name, fontsize=10)
    for ax in list(axes.flat)[len(cases):]:
        ax.set_visible(False)
    rest = f"; best over {', '.join(keys[2:])}" if len(keys) > 2 else ""
    way = "largest" if rank.largest else "smallest"
    fig.suptitle(f"{rank.metric} over the swept {'keys' if two else 'key'} ({way} is best; x: no value{rest})",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
