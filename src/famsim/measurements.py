"""Recorded measurements of a rig, read into famsim's signals in SI units.

A lab's CSV comes with a data spec (:mod:`famsim.config.dataspec`) that names its columns and
units; famsim's own run CSVs (``<case>.csv``) are read with no spec, by their header. What
cannot be a recording of this rig is refused with one line (:class:`DataError`): a column the
spec names and the file lacks, a value that is not a number, times that do not increase, too
few samples, values whose size says their unit is wrong (a pressure peaking at 549 Pa was given
in kPa, bar or psi). Nothing here knows the physics: the fit (:mod:`famsim.fit`) replays them.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from famsim.config.dataspec import SI, UNITS, Column, DataSpec, is_input, kind_of, load_spec
from famsim.config.paths import exists, is_file
from famsim.errors import DataError, brief

MAX_BYTES = 200_000_000  # about an hour of 1 kHz data with a dozen columns
MIN_ROWS = 100  # fewer cannot show a step or a cycle at any rate famsim runs

# Plausible peaks of |value| in SI by kind, and what a value outside them most likely was.
_TOO_SMALL = {"pressure": (1e3, "kPa or bar or psi given as Pa?")}
_TOO_LARGE = {"pressure": (1e8, "Pa given as kPa, bar or psi?"), "length": (1.0, "mm or in given as m?"),
              "force": (1e5, "N given as kN?"), "voltage": (100.0, "mV or % given as V?"),
              "angle": (100.0, "deg given as rad?")}


@dataclass(frozen=True)
class Measured:
    """One recording in famsim's signals: ``t`` from 0 (s), each signal in SI units."""

    source: str
    t: np.ndarray
    signals: dict[str, np.ndarray]
    mode: str  # replay (the recorded valve command, open loop) or closed (the scene's controller)
    fit: tuple[str, ...]  # the signals a fit compares
    case: str | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def inputs(self) -> dict[str, np.ndarray]:
        return {k: v for k, v in self.signals.items() if is_input(k) and k != "t"}


def data_spec(path: str | Path) -> DataSpec:
    """The spec of a recording: a YAML data spec as written, or a famsim run CSV (``.csv``)
    read by its header: every column that is a famsim signal, in SI units."""
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        return load_spec(path)
    header = _header(path)
    columns = {c: Column(c, SI[kind_of(c)]) for c in header if kind_of(c) is not None}
    if "t" not in columns:
        raise DataError(str(path), "", "not a famsim run CSV (no t column); give a data spec (YAML) that "
                        "maps its columns")
    mode = "replay" if "u_cmd" in columns else "closed"
    fit = tuple(c for c in columns if not is_input(c) or (mode == "closed" and c == "u_cmd"))
    return DataSpec(str(path.resolve()), columns, mode, fit, None, str(path))


def _header(path: Path) -> list[str]:
    source = str(path)
    if not is_file(path):
        raise DataError(source, "", "not a regular file" if exists(path) else "no such recording")
    size = os.stat(path).st_size
    if size > MAX_BYTES:
        raise DataError(source, "", f"{size} bytes; a recording is read up to {MAX_BYTES} bytes")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            return [c.strip() for c in next(csv.reader(f), [])]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DataError(source, "", f"not a CSV file ({str(exc)[:80]})") from None


def read_measurement(spec: DataSpec, u_max: float) -> Measured:
    """The recording ``spec`` names, checked and converted to SI (``%`` of the valve's rated
    input ``u_max``, V). A famsim run CSV drops a column that is empty throughout (the chamber
    pressures of the reduced cylinder)."""
    path = Path(spec.file)
    source = spec.source if spec.source.endswith(".csv") else f"{spec.source}: {path.name}"
    header = _header(path)
    own = spec.source.endswith(".csv")
    where = {}
    for sig, col in spec.columns.items():
        if col.column not in header:
            raise DataError(source, f"columns.{sig}", f"column {brief(col.column)} is not in the file; its "
                            f"columns are {brief(', '.join(header), 200)}")
        where[sig] = header.index(col.column)
    try:
        rows = np.genfromtxt(path, delimiter=",", skip_header=1, usecols=list(where.values()), ndmin=2,
                             invalid_raise=True)
    except ValueError as exc:
        raise DataError(source, "", f"not a table of numbers ({str(exc).splitlines()[-1][:100]})") from None
    if len(rows) < MIN_ROWS:
        raise DataError(source, "", f"{len(rows)} samples; a recording has at least {MIN_ROWS}")
    signals, fit = {}, list(spec.fit)
    for j, (sig, col) in enumerate(spec.columns.items()):
        values = rows[:, j]
        bad = np.flatnonzero(~np.isfinite(values))
        if own and bad.size == len(values) and sig != "t":  # e.g. P_A of the reduced cylinder
            fit = [s for s in fit if s != sig]
            continue
        if bad.size:
            raise DataError(source, f"columns.{sig}", f"column {brief(col.column)} has no number at row "
                            f"{bad[0] + 2} (NaN, blank or text; {bad.size} such rows)")
        kind = kind_of(sig)
        factor = UNITS[kind][col.unit] * (u_max if col.unit == "%" else 1.0)
        signals[sig] = values * factor
        _check_plausible(signals[sig], sig, kind, col, source)
    t = signals.pop("t")
    _check_time(t, source, spec.columns["t"])
    if not fit:
        raise DataError(source, "fit", "no measured output left to compare")
    return Measured(source, t - t[0], signals, spec.mode, tuple(fit), spec.case)


def _check_time(t: np.ndarray, source: str, col: Column) -> None:
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0.0)
    if bad.size:
        k = bad[0] + 1
        what = "repeats" if dt[bad[0]] == 0.0 else "goes back"
        raise DataError(source, "columns.t", f"time {what} at row {k + 2} ({t[k]:.6g} s after {t[k - 1]:.6g} s): "
                        "times must increase")
    step = float(np.median(dt))
    if step < 1e-5:
        raise DataError(source, "columns.t", f"a median sample interval of {step:.3g} s is implausible for "
                        f"this rig (unit {col.unit}: s given as ms?)")
    if step > 0.05:
        raise DataError(source, "columns.t", f"a median sample interval of {step:.3g} s is too coarse for "
                        f"this rig's dynamics (unit {col.unit}: ms given as s?)")


def _check_plausible(v: np.ndarray, sig: str, kind: str, col: Column, source: str) -> None:
    peak = float(np.max(np.abs(v)))
    si = SI[kind]
    if kind in _TOO_SMALL and 0.0 < peak < _TOO_SMALL[kind][0]:
        raise DataError(source, f"columns.{sig}", f"peak {peak:.4g} {si} is implausible for a {kind} "
                        f"(unit {col.unit}: {_TOO_SMALL[kind][1]})")
    if kind in _TOO_LARGE and peak > _TOO_LARGE[kind][0]:
        raise DataError(source, f"columns.{sig}", f"peak {peak:.4g} {si} is implausible for a {kind} "
                        f"(unit {col.unit}: {_TOO_LARGE[kind][1]})")
