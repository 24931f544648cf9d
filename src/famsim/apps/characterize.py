"""``famsim characterize``: the characterization maps of each case's FAM (isobaric
force-contraction, isometric force-pressure, free contraction) as CSV files and one figure per
case, written by the output-folder rule of ``famsim run`` (famsim.apps.outputs) (docs/model.md §2.5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from famsim.apps.outputs import Mark, staged, writing
from famsim.config.scene import CaseConfig, Scene
from famsim.sim.characterize import COLUMNS, Map, characterize

_HEADER = ",".join((*COLUMNS, "segment"))  # segment: which held pressure (isobaric) or strain (isometric)


def _figure(case: CaseConfig, maps: list[Map], path: Path) -> None:
    iso, metric, free = maps
    fig = Figure(figsize=(13, 4))
    axes = fig.subplots(1, 3)
    for j in np.unique(iso.segment):
        s = iso.segment == j
        axes[0].plot(100 * iso["eps"][s], iso["F"][s], label=f"{iso['P'][s][0] / 1e3:.0f} kPa")
    axes[0].set(xlabel="contraction (%)", ylabel="F (N)", title="isobaric")
    for j in np.unique(metric.segment):
        s = metric.segment == j
        axes[1].plot(metric["P"][s] / 1e3, metric["F"][s], label=f"{100 * metric['eps'][s].mean():.1f} %")
    axes[1].set(xlabel="P (kPa)", ylabel="F (N)", title="isometric")
    axes[2].plot(free["P"] / 1e3, 100 * free["eps"], color="k")
    axes[2].set(xlabel="P (kPa)", ylabel="contraction (%)", title="free contraction")
    for ax in axes[:2]:
        ax.legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{case.name}: {case.fam.model} FAM, L0 {case.fam.L0:g} m", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def characterize_scene(scene: Scene, out: Path, cases: list[CaseConfig] | None = None) -> list[Path]:
    """Characterize each case's FAM; write ``<case>_<map>.csv`` and ``<case>.png`` into ``out``
    once all are done. Returns the files written."""
    cases = list(scene.cases if cases is None else cases)
    out = Path(out)
    names = []
    with staged(out, characterize_mark(scene, cases)) as tmp:  # the output-folder rule of famsim run
        for case in cases:
            maps = characterize(case)
            with writing(out):
                for mp in maps:
                    name = f"{case.name}_{mp.name}.csv"
                    np.savetxt(tmp / name, np.column_stack([mp.data, mp.segment]), delimiter=",",
                               header=_HEADER, comments="", fmt="%.9g")
                    names.append(name)
                _figure(case, maps, tmp / f"{case.name}.png")
            names.append(f"{case.name}.png")
    return [out / n for n in names]


def characterize_mark(scene: Scene, cases: list[CaseConfig]) -> Mark:
    """The marker of a characterization folder: replaced only by the same scene and cases."""
    return Mark("characterize", scene.name, tuple(c.name for c in cases))
