"""Headless runs of a scene: simulate each case, compute metrics, write the output folder.

Outputs go to a hidden sibling folder that replaces the destination as a whole only when every
case has finished (:func:`famsim.apps.outputs.staged`), so a failed or interrupted run leaves no
half-written folder behind and the previous one as it was.

Cases run on all cores (:mod:`famsim.apps.pool`, the sweeps' workers): each worker simulates a
case and writes its CSV, figures and recording into the staged folder, and sends back its summary
and its panel of the overview figure, drawn there. They come back in the scene's order, so the output
is that of a serial run. A run whose records are wanted in this process (the video export) and
one with external controllers (each binds the same port) run here, one case after another.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from famsim.apps.outputs import Mark, staged, writing
from famsim.apps.plots import bundle_figure, case_figure, overview_figure, overview_tile, trace
from famsim.apps.pool import processes
from famsim.config.scene import CaseConfig, Scene
from famsim.metrics.summary import case_summary, json_safe, load_title
from famsim.physics import callbacks
from famsim.records import Record, save_recording, write_csv
from famsim.sim.simulation import Simulation


def run_mark(scene: Scene, cases: Sequence[CaseConfig]) -> Mark:
    """The marker of a run folder: it may be replaced only by a run of the same scene and cases."""
    return Mark("run", scene.name, tuple(c.name for c in cases))


def run_case(case: CaseConfig, tmp: Path, out: Path, figures: bool, record: bool,
             keep: bool = False) -> tuple[dict, np.ndarray | None, Record | None]:
    """Simulate one case and write its files into ``tmp`` (the staged ``out``); return its summary
    entry, its panel of the overview figure (with ``figures``) and, with ``keep``, its record."""
    with Simulation(case) as sim:  # an external controller's port is freed for the next case
        rec = sim.run()
    entry = case_summary(case, rec)
    title = load_title(case)
    tr = trace(rec, title, entry["emulation"]["nrmse"])  # what both of its position figures draw
    with writing(out):
        if record:  # states for `famsim view --replay`
            save_recording(tmp / f"{case.name}.npz", case, rec, sim.dt)
        write_csv(rec, tmp / f"{case.name}.csv")
        if figures:
            case_figure(rec, tr, tmp / f"{case.name}.png")
            if rec.mu_pressure is not None:
                bundle_figure(rec, title, rec.energy, tmp / f"{case.name}_bundle.png")
    tile = overview_tile(tr) if figures else None
    return entry, tile, rec if keep else None


def workers_for(cases: Sequence[CaseConfig], keep: bool) -> int:
    """Processes for ``cases``: all cores, or one (this process) when records are kept or a case
    has an external controller."""
    if keep or any(c.controller.type == "external" for c in cases):
        return 1
    return max(1, min(os.cpu_count() or 1, len(cases)))


def run_scene(scene: Scene, out: Path, cases: list[CaseConfig] | None = None,
              on_case: Callable[[dict], None] | None = None, figures: bool = True,
              record: bool = False, on_record: Callable[[CaseConfig, Record, float], None] | None = None,
              workers: int | None = None) -> dict:
    """Run ``cases`` (default: all of the scene) and write ``out`` atomically; return the summary.

    ``out`` must be new, empty or a previous run of the same scene and cases
    (:func:`famsim.apps.outputs.check_out`), else :class:`~famsim.errors.OutputError`.
    ``on_case`` gets each case's summary entry as it finishes (in the scene's order), ``on_record``
    its case, record and control period (the video export). ``workers`` caps the processes."""
    cases = list(scene.cases if cases is None else cases)
    out = Path(out)
    keep = on_record is not None
    n = min(max(1, workers or len(cases)), workers_for(cases, keep))
    with staged(out, run_mark(scene, cases)) as tmp:
        entries, tiles = [], []
        one = functools.partial(run_case, tmp=tmp, out=out, figures=figures, record=record, keep=keep)
        if n > 1:
            callbacks.warm()  # loaded once here: every forked worker has them
            results = processes(one, cases, n, ordered=True)
        else:
            results = ((case, one(case)) for case in cases)
        with contextlib.closing(results):  # an error here (a reader gone) stops the workers first
            for case, (entry, tile, rec) in results:
                entries.append(entry)
                tiles.append(tile)
                if on_case:
                    on_case(entry)
                if on_record:
                    on_record(case, rec, 1.0 / case.controller.rate_hz)
        summary = json_safe({"scene": scene.name, "source": scene.source, "cases": entries})
        with writing(out):
            if figures:
                overview_figure(tiles, scene.name, tmp / "overview.png")
            (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
