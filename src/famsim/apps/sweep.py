"""Parameter sweeps: the cartesian product of values over dotted scene keys, run on threads
(every run compiled, :mod:`famsim.sim.batch`) or in processes.

Each run is one case of the scene with some keys replaced (``controller.kp=1000,2000``,
``load.m=5:7:3`` for a linspace), validated exactly like a scene file. Its summary is written to
``DIR/runs/<id>.json``, where ``id`` hashes the run's complete configuration: re-running a sweep
skips every run already done with the same inputs, and an interrupted sweep (Ctrl-C, SIGTERM,
SIGHUP) keeps what finished, writes its results.csv and stops its workers at once.
``DIR`` must be new, empty or a sweep folder of the same scene (:mod:`famsim.apps.outputs`).
``DIR/results.csv`` has one row per run: the case, the swept keys, whether the run's acceptance
bounds (``expect:``) held (``passed``) and which failed (``failed``), then every summary metric.
Runs are seeded and independent, so results do not depend on the number of workers.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import itertools
import json
import io
import os
from pathlib import Path

from tqdm import tqdm

from famsim.apps.outputs import Mark, check_out, deferred_signals, read_mark, write_atomic, write_mark, writing
from famsim.apps.pool import processes
from famsim.apps.ranking import Rank, figure
from famsim.config.scene import CaseConfig, Scene, build, load_scene
from famsim.config.values import scalar
from famsim.errors import DivergenceError, SceneError
from famsim.metrics.expect import diverged
from famsim.metrics.summary import case_summary, json_safe
from famsim.model.checks import check_case, check_scene
from famsim.sim import batch
from famsim.sim.simulation import Simulation, check_plugins


def _set_path(tree: dict, path: str, value) -> None:
    *parents, leaf = path.split(".")
    node = tree
    for p in parents:
        if not isinstance(node.get(p), dict):
            node[p] = {}  # an unknown section: build() below names it
        node = node[p]
    node[leaf] = value


def expand(scene: Scene, grid: dict[str, list], source: str = "--set") -> list[tuple[CaseConfig, dict]]:
    """Every (case, {key: value}) of the cartesian product over the scene's cases, validated."""
    keys = list(grid)
    runs = []
    for base in scene.cases:
        for combo in itertools.product(*(grid[k] for k in keys)):
            tree = dataclasses.asdict(base)
            for k, v in zip(keys, combo, strict=True):
                if k == "name" or k.startswith("name."):
                    raise SceneError(source, k, "the case name cannot be swept")
                _set_path(tree, k, v)
            case = build(CaseConfig, tree, source, "")
            where = ", ".join(f"{k}={v}" for k, v in zip(keys, combo, strict=True))
            check_case(case, source, where)
            check_plugins(case, source, where)  # here, not in a worker: one line before any run
            runs.append((case, dict(zip(keys, combo, strict=True))))
    return runs


def run_id(case: CaseConfig) -> str:
    """Hash of the run's complete configuration: same inputs, same id."""
    text = json.dumps(dataclasses.asdict(case), sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def run_one(case: CaseConfig) -> dict:
    """Simulate one case and return its summary (the worker function).

    A run that diverges is a result too (where the emulation envelope ends): it is returned with
    ``status: "diverged"`` and its message, no metrics, and every acceptance bound failed.
    """
    try:
        with Simulation(case) as sim:
            return _entry(case, sim.run(), None)
    except DivergenceError as exc:
        return _entry(case, None, exc)


def _entry(case: CaseConfig, record, error: DivergenceError | None) -> dict:
    """A run's summary entry, from its record or the error that ended it."""
    if error is not None:
        return {"status": "diverged", "error": str(error), "name": case.name,
                "expectations": diverged(case.expect)}
    return {"status": "ok", **json_safe(case_summary(case, record))}


_METRICS = ("x_ss", "x_peak", "overshoot_pct", "t_peak", "t_settle_2pct", "wd_rad_s", "wd_method", "zeta_app",
            "wn_app")
_COLUMNS = (["input"] + [f"{s}.{k}" for s in ("desired", "actual") for k in _METRICS]
            + [f"sine.{k}" for k in ("gain", "phase_deg", "tracking_rms_m")]
            + [f"emulation.{k}" for k in ("nrmse", "delay_ms", "max_abs_err_m", "settled_rms_err_m")]
            + ["tracking_delay_ms", "hit_end_stop", "sim_time_s", "wall_s"])


def _flatten(entry: dict) -> dict:
    """One results.csv row of metrics; empty cells for a diverged run. ``passed``: every
    acceptance bound held; ``failed``: the bounds that did not."""
    checks = entry.get("expectations", [])
    out = {"status": entry.get("status", "ok"), "passed": all(e["passed"] for e in checks),
           "failed": "; ".join(e["message"] for e in checks if not e["passed"])}
    for col in _COLUMNS:
        section, _, key = col.partition(".")
        out[col] = entry.get(section, {}).get(key) if key else entry.get(col)
    return out


def finished(runs: list[tuple[CaseConfig, dict]], out: Path) -> list[tuple[CaseConfig, dict, dict]]:
    """(case, swept values, stored summary) of every run of the sweep in ``out`` that is done."""
    done = []
    for case, values in runs:
        path = out / "runs" / f"{run_id(case)}.json"
        if path.is_file():
            done.append((case, values, json.loads(path.read_text())))
    return done


def _write_results(out: Path, runs: list[tuple[CaseConfig, dict]]) -> int:
    rows = [{"case": case.name, **values, "run_id": run_id(case), **_flatten(entry)}
            for case, values, entry in finished(runs, out)]
    if rows:
        text = io.StringIO(newline="")
        w = csv.DictWriter(text, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
        write_atomic(out / "results.csv", text.getvalue())
    return len(rows)


def _local(todo: list[CaseConfig], workers: int):
    """(case, summary) as local worker processes finish them."""
    return processes(run_one, todo, workers)


def _threads(todo: list[CaseConfig], workers: int):
    """(case, summary) as threads of this process finish them (famsim.sim.batch): for sweeps
    whose every run takes the compiled loop, which runs without the GIL."""
    for i, entry in batch.imap(todo, workers, _entry):
        yield todo[i], entry


def _ray(todo: list[CaseConfig], address: str | None):
    """(case, summary) as a Ray cluster finishes them: the same run function, sent as tasks."""
    try:
        import ray
    except ImportError:
        raise SceneError("--backend", "ray", "Ray is not installed: pip install 'famsim[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(run_one)
    pending = {remote.remote(c): c for c in todo}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                yield pending.pop(ref), ray.get(ref)
    except BaseException:
        for ref in pending:
            ray.cancel(ref)
        raise


def run_sweep(runs: list[tuple[CaseConfig, dict]], out: Path, workers: int | None = None,
              progress: bool = True, label: str = "sweep", backend: str = "processes",
              address: str | None = None) -> tuple[int, int]:
    """Run the expanded sweep (:func:`expand`) into ``out``; return (runs done now, rows).

    ``label`` is the scene's name: the progress bar's, and the folder's marker (a sweep folder
    takes more sweeps of the same scene only). ``backend`` is ``processes`` (local, ``workers`` of
    them, default all cores: threads of this process when every run takes the compiled loop,
    :mod:`famsim.sim.batch`, else processes) or ``ray`` (``ray.init(address=address)``; None
    starts a local cluster).
    """
    out = Path(out)
    mark = Mark("sweep", label)
    real = check_out(out, mark)
    with writing(out):
        real.mkdir(parents=True, exist_ok=True)
        if read_mark(real) is None:  # the marker first: an interrupt here leaves an empty folder
            write_mark(real, mark)
        (real / "runs").mkdir(exist_ok=True)
    todo = [c for c, _ in runs if not (out / "runs" / f"{run_id(c)}.json").is_file()]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    done = 0
    bar = tqdm(total=len(runs), initial=len(runs) - len(todo), unit="run", disable=not progress,
               desc=label, dynamic_ncols=True)
    if backend == "ray":
        results = _ray(todo, address)
    elif all(batch.supports(c) for c in todo):
        results = _threads(todo, workers)
    else:
        results = _local(todo, workers)
    try:
        with writing(out):
            for case, entry in results:
                # a run's file exists only once it is complete
                write_atomic(out / "runs" / f"{run_id(case)}.json", json.dumps(entry, indent=1))
                done += 1
                bar.update()
    finally:
        results.close()  # an interrupt while writing: stop the workers now, not at garbage collection
        bar.close()
        with deferred_signals(), writing(out):
            rows = _write_results(out, runs)
    return done, rows


def ranking_figure(done: list[tuple[CaseConfig, dict, dict]], keys: list[str], rank: Rank, out: Path) -> Path:
    """:func:`famsim.apps.ranking.figure` as ``out/<metric>.png``, whole or not at all."""
    path = out / f"{rank.metric}.png"
    tmp = out / f".{rank.metric}.tmp.png"
    with deferred_signals(), writing(out):
        figure(done, keys, rank, tmp)
        os.replace(tmp, path)
    return path


def run_scene_sweep(path: str | Path, out: str | Path, workers: int | None = None) -> list[dict]:
    """Run a scene's own ``sweep:`` section into ``out``; return results.csv as dicts of floats
    (text cells kept as text, empty cells as None). The built-in studies start here."""
    scene = check_scene(load_scene(path))
    run_sweep(expand(scene, scene.sweep, str(path)), Path(out), workers=workers, label=scene.name)
    with open(Path(out) / "results.csv") as f:
        return [{k: scalar(v) if v != "" else None for k, v in row.items()} for row in csv.DictReader(f)]
