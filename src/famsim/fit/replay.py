"""Recordings replayed through a scene's case: the rollouts and residuals of a fit.

A recording (:class:`~famsim.measurements.Measured`) becomes a case of the scene: its duration,
its measured FAM pressure as the pressure input (a profile), and, in ``replay`` mode, its valve
command replayed open loop (``controller.type: replay``); in ``closed`` mode the scene's own
controller runs. The model predicts the noise-free signals: sensor noise is off in every rollout.
The residual of a signal is (simulated - measured) / sigma at each control tick, sigma the
measurement's noise estimated from its second differences (never below 1e-4 of its range), so
that signals of any unit weigh by what they can tell.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from famsim.config.scene import CaseConfig, validate_case, with_overrides
from famsim.errors import DivergenceError, SceneError
from famsim.fit.keys import FitKey
from famsim.measurements import Measured
from famsim.metrics.response import noise_sigma
from famsim.records import table
from famsim.sim.simulation import Simulation


def replay_case(case: CaseConfig, meas: Measured, folder: Path, tag: str) -> CaseConfig:
    """``case`` driven by the recording: its inputs written as CSV series into ``folder``."""
    rate = case.controller.rate_hz
    duration = math.floor(meas.duration * rate + 1e-6) / rate
    change: dict = {"sim": {"duration": duration},
                    "sensors": {"load_cell_noise": 0.0, "lvdt_noise": 0.0}}
    p = meas.signals.get("P_fam", meas.signals.get("P_mu1") if "P_mu2" not in meas.signals else None)
    if p is not None:
        path = folder / f"{tag}_pressure.csv"
        np.savetxt(path, np.c_[meas.t, np.clip(p, 0.0, None)], delimiter=",", fmt="%.10g")
        change["pressure"] = {"type": "profile", "file": str(path), "t0": 0.0}
    if meas.mode == "replay":
        path = folder / f"{tag}_command.csv"
        np.savetxt(path, np.c_[meas.t, meas["u_cmd"]], delimiter=",", fmt="%.10g")
        change["controller"] = {"type": "replay", "file": str(path)}
    out = with_overrides(case, **change)
    validate_case(out, meas.source, "replay")
    return out


@dataclass(frozen=True)
class Target:
    """One recording as a fit compares it: its case, the tick times and the measured signals
    there, and each signal's weight."""

    case: CaseConfig
    name: str
    t: np.ndarray
    measured: dict[str, np.ndarray]
    sigma: dict[str, float]

    @classmethod
    def of(cls, case: CaseConfig, meas: Measured, folder: Path, tag: str) -> Target:
        c = replay_case(case, meas, folder, tag)
        t = np.arange(c.n_ticks + 1) / c.controller.rate_hz
        measured = {s: np.interp(t, meas.t, meas[s]) for s in meas.fit}
        sigma = {s: noise_sigma(meas[s]) for s in meas.fit}
        return cls(c, tag, t, measured, sigma)


def simulate(case: CaseConfig) -> dict[str, np.ndarray]:
    """The record's columns of a rollout (DivergenceError if it blew up)."""
    with Simulation(case) as sim:
        rec = sim.run()
    names, rows = table(rec)
    return {n: rows[:, i] for i, n in enumerate(names)}


def with_values(case: CaseConfig, keys: list[FitKey], values: np.ndarray) -> CaseConfig:
    for k, v in zip(keys, values, strict=True):
        case = k.set(case, float(v))
    return case


def residual(targets: list[Target], keys: list[FitKey], values: np.ndarray) -> np.ndarray:
    """The weighted residuals of every target at ``values``; NaN where a rollout diverged or the
    values make no valid case (the solver then steps back)."""
    parts = []
    for tg in targets:
        n = sum(len(tg.t) for _ in tg.measured)
        try:
            case = with_values(tg.case, keys, values)
            validate_case(case, "<fit>", tg.name)
            sim = simulate(case)
        except (DivergenceError, SceneError):
            parts.append(np.full(n, np.nan))
            continue
        for s, y in tg.measured.items():
            parts.append((sim[s][: len(y)] - y) / tg.sigma[s])
    return np.concatenate(parts)


def predictions(targets: list[Target], keys: list[FitKey], values: np.ndarray) -> list[dict[str, np.ndarray] | None]:
    """Each target's simulated signals at ``values`` (None: diverged)."""
    out = []
    for tg in targets:
        try:
            out.append(simulate(with_values(tg.case, keys, values)))
        except DivergenceError:
            out.append(None)
    return out


def nrmse(sim: np.ndarray, meas: np.ndarray) -> float:
    """RMS of (simulated - measured) over the measured signal's range (peak to peak)."""
    span = float(np.ptp(meas)) or 1.0
    return float(np.sqrt(np.mean((sim[: len(meas)] - meas) ** 2)) / span)


# ----------------------------------------------------------------------------- parallel rollouts

_WORK: tuple[list[Target], list[FitKey]] | None = None


def _init(targets: list[Target], keys: list[FitKey]) -> None:
    global _WORK
    _WORK = (targets, keys)


def _one(values: np.ndarray) -> np.ndarray:
    return residual(_WORK[0], _WORK[1], values)


class Rollouts:
    """Evaluates parameter vectors' residuals, several at once in a process pool of ``workers``
    (1: in this process). Each worker holds the targets once; a call sends only the vectors."""

    def __init__(self, targets: list[Target], keys: list[FitKey], workers: int | None = None) -> None:
        self.targets, self.keys = targets, keys
        self.workers = max(1, min(workers or os.cpu_count() or 1, len(keys) + 1))
        self.pool = None
        if self.workers > 1:
            self.pool = cf.ProcessPoolExecutor(self.workers, initializer=_init, initargs=(targets, keys))

    def __call__(self, points: list[np.ndarray]) -> list[np.ndarray]:
        if self.pool is None or len(points) == 1:
            return [residual(self.targets, self.keys, p) for p in points]
        return list(self.pool.map(_one, points))

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)

    def __enter__(self) -> Rollouts:
        return self

    def __exit__(self, *_) -> None:
        self.close()
