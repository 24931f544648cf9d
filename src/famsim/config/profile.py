"""Recorded series a scene names: FAM pressure profiles (CSV rows ``t, P``) and replayed valve
commands (CSV rows ``t, u``)."""

from __future__ import annotations

import functools
import os

import numpy as np

from famsim.config.paths import exists, is_file

MAX_BYTES = 50_000_000  # about two million rows: hours of a 1 kHz recording


@functools.lru_cache(maxsize=32)
def load_profile(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, P) of a recorded pressure profile: CSV rows ``t, P`` in s and Pa, t increasing, P >= 0."""
    return _load_series(path, "a pressure profile", "P", nonnegative=True)


@functools.lru_cache(maxsize=32)
def load_command(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, u) of a recorded valve command (``controller.type: replay``): CSV rows ``t, u`` in s
    and V, t increasing."""
    return _load_series(path, "a valve command", "u", nonnegative=False)


def _load_series(path: str, what: str, name: str, nonnegative: bool) -> tuple[np.ndarray, np.ndarray]:
    """Two columns of a CSV file: a regular file of at most MAX_BYTES, checked before reading,
    since a device such as /dev/zero or a named pipe would be read forever."""
    if not is_file(path):
        raise ValueError(f"{path}: {'not a regular file' if exists(path) else 'no such file'}")
    size = os.stat(path).st_size
    if size > MAX_BYTES:
        raise ValueError(f"{path}: {size} bytes; {what} is at most {MAX_BYTES} bytes")
    try:
        data = np.loadtxt(path, delimiter=",", ndmin=2, comments="#", skiprows=_header_rows(path))
    except ValueError as exc:
        raise ValueError(f"{path}: not a CSV of t, {name} rows ({exc})") from None
    if data.shape[1] != 2 or len(data) < 2:
        raise ValueError(f"{path}: expected at least two rows of two columns t, {name}")
    t, v = data[:, 0], data[:, 1]
    if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(data)) or (nonnegative and np.any(v < 0)):
        raise ValueError(f"{path}: t must increase and {name} must be finite" + (" and >= 0" if nonnegative else ""))
    return t, v


def _header_rows(path: str) -> int:
    with open(path) as f:
        first = f.readline()
    try:
        [float(v) for v in first.split(",")]
        return 0
    except ValueError:
        return 1
