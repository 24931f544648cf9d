"""Data specs: how a lab's recording (a CSV file) maps onto famsim's signals.

A spec is a YAML file beside the CSV::

    file: rig_run1.csv                 # the recording, relative to the spec
    case: m5_z20                       # the scene's case it was taken with (default: the first)
    mode: replay                       # replay: the recorded valve command, open loop;
                                       # closed: the scene's own controller (default: replay
                                       # when u_cmd is mapped, else closed)
    columns:                           # famsim signal: the lab's column and its unit
      t: {column: time, unit: ms}
      u_cmd: {column: valve, unit: "%"}    # percent of valve.u_max
      x_act: {column: lvdt, unit: mm}
      F_cell: {column: load, unit: lbf}
      P_A: {column: cap_psi, unit: psi}
    fit: [x_act, F_cell, P_A]          # signals the residual compares (default: every output)

The signals (:data:`SIGNALS`) are the record's own (README: the record's columns): ``t``, the
valve command ``u_cmd``, the FAM or MU pressures (``P_fam``, ``P_mu1``, ...), the piston
``x_act``, the load-cell force ``F_cell``, the chamber pressures ``P_A``, ``P_B`` and a limb's
joint angle ``q_act:<joint>``. A spec is read without numpy: the CSV is read by
:mod:`famsim.measurements`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from famsim.config.yamlfile import load_yaml, read_scene_text
from famsim.errors import DataError, SceneError, brief

# The kind of quantity of each signal; a pattern for the numbered and named ones.
KINDS = {"t": "time", "u_cmd": "voltage", "P_fam": "pressure", "x_act": "length", "F_cell": "force",
         "P_A": "pressure", "P_B": "pressure"}
_PATTERNS = ((re.compile(r"P_mu([1-9]|1[0-2])"), "pressure"), (re.compile(r"q_act:[\w.\[\]-]+"), "angle"))

# unit -> factor to SI, by kind; "%" (of the valve's rated input u_max) is scaled where the scene is known.
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3},
    "length": {"m": 1.0, "mm": 1e-3, "in": 0.0254},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "psi": 6894.757293168},
    "force": {"N": 1.0, "kN": 1e3, "lbf": 4.4482216152605},
    "voltage": {"V": 1.0, "mV": 1e-3, "%": 0.01},
    "angle": {"rad": 1.0, "deg": 0.017453292519943295},
}
SI = {"time": "s", "length": "m", "pressure": "Pa", "force": "N", "voltage": "V", "angle": "rad"}
INPUTS = ("t", "u_cmd", "P_fam")  # what a replay feeds in; P_mu1 too with one MU (never compared)


def kind_of(signal: str) -> str | None:
    """The kind of quantity of a famsim signal name, None for a name that is no signal."""
    if signal in KINDS:
        return KINDS[signal]
    for pattern, kind in _PATTERNS:
        if pattern.fullmatch(signal):
            return kind
    return None


def is_input(signal: str) -> bool:
    return signal in INPUTS or signal.startswith("P_mu")


@dataclass(frozen=True)
class Column:
    column: str
    unit: str


@dataclass(frozen=True)
class DataSpec:
    file: str  # absolute path of the CSV
    columns: dict[str, Column] = field(default_factory=dict)  # signal -> lab column
    mode: str = "replay"
    fit: tuple[str, ...] = ()  # compared signals
    case: str | None = None
    source: str = "<spec>"


MODES = ("replay", "closed")
_KEYS = ("file", "case", "mode", "columns", "fit")


def parse_spec(data: Any, source: str) -> DataSpec:
    """Validate a spec mapping (as loaded from YAML); every problem one :class:`DataError` line."""
    if not isinstance(data, dict):
        raise DataError(source, "", "a data spec is a mapping with file and columns")
    for k in data:
        if k not in _KEYS:
            raise DataError(source, str(k)[:60], "unknown key; allowed: " + ", ".join(_KEYS))
    file = data.get("file")
    if not isinstance(file, str) or not file:
        raise DataError(source, "file", "name the recording's CSV file (relative to the spec)")
    path = Path(file) if Path(file).is_absolute() else Path(source).parent / file
    raw = data.get("columns")
    if not isinstance(raw, dict) or not raw:
        raise DataError(source, "columns", "map famsim's signals to the file's columns, e.g. "
                        "t: {column: time, unit: s}")
    columns = {}
    for sig, col in raw.items():
        key = f"columns.{str(sig)[:60]}"
        kind = kind_of(sig) if isinstance(sig, str) else None
        if kind is None:
            raise DataError(source, key, "not a famsim signal; use t, u_cmd, P_fam, P_mu1.., x_act, F_cell, "
                            "P_A, P_B or q_act:<joint>")
        if isinstance(col, str):
            col = {"column": col}
        if not isinstance(col, dict) or not isinstance(col.get("column"), str) or set(col) - {"column", "unit"}:
            raise DataError(source, key, f"{brief(col)}: give {{column: NAME, unit: UNIT}}")
        unit = col.get("unit", SI[kind])
        if unit not in UNITS[kind]:
            raise DataError(source, f"{key}.unit", f"{brief(unit)} is not a unit of {kind}; use "
                            + ", ".join(UNITS[kind]))
        columns[sig] = Column(col["column"], unit)
    if "t" not in columns:
        raise DataError(source, "columns.t", "missing: map the time column")
    mode = data.get("mode", "replay" if "u_cmd" in columns else "closed")
    if mode not in MODES:
        raise DataError(source, "mode", f"{brief(mode)} is not allowed; use replay or closed")
    if mode == "replay" and "u_cmd" not in columns:
        raise DataError(source, "mode", "replay needs the recorded valve command: map u_cmd")
    outputs = tuple(s for s in columns if not is_input(s) or (mode == "closed" and s == "u_cmd"))
    fit = data.get("fit", list(outputs))
    if not isinstance(fit, list) or not fit or not all(isinstance(s, str) for s in fit):
        raise DataError(source, "fit", "a non-empty list of mapped signals")
    for s in fit:
        if s not in columns:
            raise DataError(source, "fit", f"{brief(s)} is not mapped in columns")
        if s not in outputs:
            raise DataError(source, "fit", f"{s} is an input of a {mode} run; compare outputs: " + ", ".join(outputs))
    case = data.get("case")
    if case is not None and not isinstance(case, str):
        raise DataError(source, "case", f"{brief(case)} is not a case name")
    return DataSpec(str(path.resolve()), columns, mode, tuple(fit), case, source)


def load_spec(path: str | Path) -> DataSpec:
    """Read and validate a data spec file."""
    source = str(path)
    try:
        text = read_scene_text(Path(path))
    except SceneError as exc:  # the bounds of a scene file, said of a spec
        raise DataError(source, "", exc.problem.replace("scene file", "data spec")) from None
    return parse_spec(load_yaml(text, source), source)
