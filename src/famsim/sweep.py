"""Parameter sweeps: the cartesian product of values over dotted scene keys, run in processes.

Each run is one case of the scene with some keys replaced (``controller.kp=1000,2000``,
``load.m=5:7:3`` for a linspace), validated exactly like a scene file. Its summary is written to
``DIR/runs/<id>.json``, where ``id`` hashes the run's complete configuration: re-running a sweep
skips every run already done with the same inputs, and an interrupted sweep keeps what finished.
``DIR/results.csv`` has one row per run: the case, the swept keys, then every summary metric.
Runs are seeded and independent, so results do not depend on the number of workers.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import hashlib
import itertools
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from famsim.runner import json_safe, case_summary
from famsim.scene import CaseConfig, Scene, SceneError, build
from famsim.sim import Simulation


def parse_values(text: str) -> list:
    """``a,b,c`` (numbers or words) or ``start:stop:n`` (n evenly spaced numbers, inclusive)."""
    if text.count(":") == 2 and "," not in text:
        start, stop, n = text.split(":")
        try:
            count = int(n)
            values = np.linspace(float(start), float(stop), count)
        except ValueError:
            raise ValueError(f"{text!r}: expected start:stop:n with numbers and an integer n") from None
        if count < 1:
            raise ValueError(f"{text!r}: n must be >= 1")
        return [float(v) for v in values]
    return [_scalar(v.strip()) for v in text.split(",") if v.strip()]


def _scalar(text: str):
    if text.lower() in ("null", "none"):
        return None
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_sets(sets: Sequence[str], source: str = "--set") -> dict[str, list]:
    """``["key=values", ...]`` -> {key: [values]}."""
    grid: dict[str, list] = {}
    for item in sets:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SceneError(source, item, "expected KEY=VALUES, e.g. controller.kp=1000,2000 or load.m=5:7:3")
        try:
            values = parse_values(text)
        except ValueError as exc:
            raise SceneError(source, key, str(exc)) from None
        if not values:
            raise SceneError(source, key, "no values")
        grid[key] = values
    return grid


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
    from famsim.scene import validate_case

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
            validate_case(case, source, ", ".join(f"{k}={v}" for k, v in zip(keys, combo, strict=True)))
            runs.append((case, dict(zip(keys, combo, strict=True))))
    return runs


def run_id(case: CaseConfig) -> str:
    """Hash of the run's complete configuration: same inputs, same id."""
    text = json.dumps(dataclasses.asdict(case), sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def run_one(case: CaseConfig) -> dict:
    """Simulate one case and return its summary (the worker function)."""
    return json_safe(case_summary(case, Simulation(case).run()))


def _flatten(entry: dict) -> dict:
    out = {}
    for section in ("desired", "actual", "emulation"):
        for k, v in entry[section].items():
            out[f"{section}.{k}"] = v
    for k in ("tracking_delay_ms", "hit_end_stop", "sim_time_s", "wall_s"):
        out[k] = entry[k]
    return out


def _write_results(out: Path, runs: list[tuple[CaseConfig, dict]]) -> int:
    rows = []
    for case, values in runs:
        path = out / "runs" / f"{run_id(case)}.json"
        if path.is_file():
            entry = json.loads(path.read_text())
            rows.append({"case": case.name, **values, "run_id": path.stem, **_flatten(entry)})
    if rows:
        fields = list(rows[0])
        tmp = out / "results.csv.tmp"
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            w.writeheader()
            w.writerows(rows)
        tmp.replace(out / "results.csv")
    return len(rows)


def run_sweep(runs: list[tuple[CaseConfig, dict]], out: Path, workers: int | None = None,
              progress: bool = True, label: str = "sweep") -> tuple[int, int]:
    """Run the expanded sweep (:func:`expand`) into ``out``; return (runs done now, rows)."""
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    todo = [(c, v) for c, v in runs if not (out / "runs" / f"{run_id(c)}.json").is_file()]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    done = 0
    bar = tqdm(total=len(runs), initial=len(runs) - len(todo), unit="run", disable=not progress,
               desc=label, dynamic_ncols=True)
    try:
        with cf.ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(run_one, c): c for c, _ in todo}
            try:
                for fut in cf.as_completed(futures):
                    case = futures[fut]
                    entry = fut.result()
                    path = out / "runs" / f"{run_id(case)}.json"
                    tmp = path.with_suffix(".tmp")
                    tmp.write_text(json.dumps(entry, indent=1))
                    tmp.replace(path)  # a run's file exists only once it is complete
                    done += 1
                    bar.update()
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
    finally:
        bar.close()
        rows = _write_results(out, runs)
    return done, rows
