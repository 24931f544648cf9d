"""FAM pressure inputs P(t) (gauge, Pa)."""

from __future__ import annotations

import functools
import math

import numpy as np

from famsim.scene import PressureConfig


@functools.lru_cache(maxsize=32)
def load_profile(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, P) of a recorded pressure profile: CSV rows ``t, P`` in s and Pa, t increasing."""
    try:
        data = np.loadtxt(path, delimiter=",", ndmin=2, comments="#", skiprows=_header_rows(path))
    except ValueError as exc:
        raise ValueError(f"{path}: not a CSV of t, P rows ({exc})") from None
    if data.shape[1] != 2 or len(data) < 2:
        raise ValueError(f"{path}: expected at least two rows of two columns t, P")
    t, p = data[:, 0], data[:, 1]
    if np.any(np.diff(t) <= 0) or np.any(p < 0) or not np.all(np.isfinite(data)):
        raise ValueError(f"{path}: t must increase and P must be finite and >= 0")
    return t, p


def _header_rows(path: str) -> int:
    with open(path) as f:
        first = f.readline()
    try:
        [float(v) for v in first.split(",")]
        return 0
    except ValueError:
        return 1


def pressure_at(cfg: PressureConfig, t: float) -> float:
    """P(t): 0 before t0; then a step to ``value``, a ramp to it over ``ramp_time``, a sine
    of ``amplitude`` and ``frequency_hz`` about it (never below 0), or the recorded profile
    (its own time axis, from t0)."""
    if t < cfg.t0:
        return 0.0
    if cfg.type == "profile":
        tp, pp = load_profile(cfg.file)
        return float(np.interp(t - cfg.t0, tp, pp))
    tau = t - cfg.t0
    if cfg.type == "step":
        return cfg.value
    if cfg.type == "ramp":
        return cfg.value * min(tau / cfg.ramp_time, 1.0)
    return max(0.0, cfg.value + cfg.amplitude * math.sin(2.0 * math.pi * cfg.frequency_hz * tau))
