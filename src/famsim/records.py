"""The record of a run: the arrays sampled at the control rate and their files.

One format for every consumer: the simulation writes a :class:`Record`, the runner saves it as
CSV (and, with ``--record``, as the npz recording that ``famsim view --replay`` and the video
export read back), metrics and figures read its columns by name.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from famsim.config.paths import is_file
from famsim.config.scene import CaseConfig, build
from famsim.errors import DataError, SceneError

COLUMNS = ("t", "x_des", "x_ref", "x_act", "F_cell", "P_A", "P_B", "u_cmd", "spool", "v_ref")
"""What the tick loop records, one row a control tick: time, desired / emulated-load / piston
positions, the load-cell force as the controller sees it, chamber pressures, valve command,
spool and the emulated load's velocity (SI units). :func:`table` adds the FAM pressures and a
limb's joint positions: the columns of the CSV and the npz (README: the record's columns)."""


@dataclass(frozen=True)
class Record:
    """Arrays sampled at the control rate, one row per tick (columns: :data:`COLUMNS`)."""

    data: np.ndarray
    hit_end_stop: bool
    wall_s: float = float("nan")  # emulation (rig + controller + recording) wall time
    wall_desired_s: float = float("nan")  # direct-coupled twin wall time
    limb_qpos: np.ndarray | None = None  # limb loads: emulated qpos | twin qpos, one row a tick
    mu_pressure: np.ndarray | None = None  # bundles: each MU's pressure in the rig, one row a tick
    active_mus: np.ndarray | None = None  # tasks: MUs recruited at each tick
    energy: dict | None = None  # hydraulic MUs: Simulation.energy() at the end
    task_qadr: int | None = None  # tasks: the tracked joint's column in each half of limb_qpos
    # the FAM pressure input at each tick (Pa): the scene's, or a plug-in controller's command
    # (the largest of its MU commands)
    pressure: np.ndarray | None = None
    bridge: dict | None = None  # an external controller's link: counts and latencies (the summary's)
    qpos_names: tuple[str, ...] | None = None  # limb loads: a name for each of the limb's qpos

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, COLUMNS.index(name)]


def table(rec: Record, rows: slice = slice(None)) -> tuple[tuple[str, ...], np.ndarray]:
    """The record's columns and their ``rows``, as the CSV and the npz hold them: :data:`COLUMNS`,
    then the FAM pressure (``P_fam``, one FAM under a pressure input) or each motor unit's
    (``P_mu1``, ...; bundles and tasks), then a limb's joint positions, emulated and desired
    (``q_act:<joint>``, ``q_des:<joint>``; ``<joint>[i]`` for a ball or free joint's entries)."""
    names, parts = list(COLUMNS), [rec.data[rows]]
    n = len(rec.data)
    if rec.mu_pressure is not None:
        names += [f"P_mu{j + 1}" for j in range(rec.mu_pressure.shape[1])]
        parts.append(rec.mu_pressure[rows])
    elif rec.pressure is not None:
        names.append("P_fam")
        parts.append(np.asarray(rec.pressure[:n])[rows].reshape(-1, 1))
    if rec.limb_qpos is not None:
        names += [f"q_{side}:{q}" for side in ("act", "des") for q in rec.qpos_names]
        parts.append(rec.limb_qpos[rows])
    return tuple(names), np.hstack(parts)


CSV_CHUNK = 10_000
"""Rows written at a time: the CSV of a long run never needs a second copy of its record."""


def write_csv(rec: Record, path: Path) -> None:
    with open(path, "w") as f:
        for start in range(0, len(rec.data), CSV_CHUNK):
            names, rows = table(rec, slice(start, start + CSV_CHUNK))
            np.savetxt(f, rows, delimiter=",", header=",".join(names) if start == 0 else "", comments="",
                       fmt="%.9g")


def save_recording(path: Path, case: CaseConfig, rec: Record, dt: float) -> None:
    """A run's states at the control rate, with its case, for ``famsim view --replay``: the
    columns of :func:`table` (the CSV's), and the FAM pressure input and limb joint positions
    the replay poses the scene with."""
    extra = {} if rec.limb_qpos is None else {"limb_qpos": rec.limb_qpos}
    pressure = np.zeros(len(rec.data)) if rec.pressure is None else rec.pressure[: len(rec.data)]
    names, rows = table(rec)
    np.savez_compressed(path, data=rows, columns=np.array(names), pressure=np.asarray(pressure),
                        dt=dt, case=json.dumps(dataclasses.asdict(case)), **extra)


MAX_BYTES = 1 << 30
"""Largest recording read back, uncompressed: an hour at 1 kHz is 0.3 GB; checked before reading,
since a few MB of npz can expand to many GB."""

_MEMBERS = {"data": 2, "pressure": 1, "dt": 0, "columns": 1, "case": 0, "limb_qpos": 2}  # name: ndim
_TEXT = ("columns", "case")  # unicode arrays; the others are float64
MAX_TEXT = 1_000_000  # the case as JSON is a few kB


def load_recording(path: str | Path) -> dict:
    """A recording of :func:`save_recording`: data (the :data:`COLUMNS`), pressure, dt, case,
    limb_qpos (or None), and every column of the file (``columns``, ``table``).

    Every array's shape and type is checked against the format and the recorded case from the
    npy headers, and the sizes from the zip directory, before any array is read."""
    path = Path(path)
    source = str(path)
    if not is_file(path):
        raise DataError(source, "", "no such recording")
    try:
        with zipfile.ZipFile(path) as zf:
            shapes = _member_shapes(zf, source)
        rows, limb, ncol = shapes["data"][0], shapes.get("limb_qpos"), shapes["columns"][0]
        if ncol < len(COLUMNS):
            raise DataError(source, "columns", f"{ncol} columns; a recording has at least {len(COLUMNS)}")
        expected = {"data": (rows, ncol), "pressure": (rows,), "columns": (ncol,)}
        if limb is not None:  # the emulated and the direct limb's qpos, side by side
            expected["limb_qpos"] = (rows, max(2, limb[1] + limb[1] % 2))
        for name, want in expected.items():
            if shapes[name] != want or rows < 2:
                raise DataError(source, name, f"shape {shapes[name]}; a recording of {rows} rows "
                                f"(at least 2) has {want}")
        with np.load(path, allow_pickle=False) as z:
            columns = tuple(str(c) for c in z["columns"])
            if columns[:len(COLUMNS)] != COLUMNS:
                raise DataError(source, "columns", "not a famsim recording of this version")
            case = build(CaseConfig, json.loads(str(z["case"])), source, "case")
            dt = float(z["dt"])
            if (limb is not None) != (case.load.type == "mjcf"):
                raise DataError(source, "limb_qpos", "present without a limb load" if limb is not None
                                else "missing: a recording of a limb load has the limbs' qpos")
            if rows != case.n_ticks + 1 or not math.isclose(dt, 1.0 / case.controller.rate_hz, rel_tol=1e-9):
                raise DataError(source, "data", f"{rows} rows at dt = {dt:g} s; its case runs "
                                f"{case.n_ticks + 1} rows at {1.0 / case.controller.rate_hz:g} s")
            table_rows = z["data"]
            return {"data": table_rows[:, :len(COLUMNS)], "pressure": z["pressure"], "dt": dt, "case": case,
                    "limb_qpos": z["limb_qpos"] if limb is not None else None, "columns": columns,
                    "table": table_rows}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        if isinstance(exc, SceneError):
            raise
        raise DataError(source, "", f"not a famsim recording ({str(exc)[:100]})") from None


def _member_shapes(zf: zipfile.ZipFile, source: str) -> dict[str, tuple[int, ...]]:
    """Each array's shape from its npy header, once the zip directory's sizes and every header's
    type are checked (a header is a few hundred bytes: nothing large is decompressed)."""
    infos = {i.filename: i for i in zf.infolist()}
    total = sum(i.file_size for i in infos.values())
    if total > MAX_BYTES:
        raise DataError(source, "", f"its arrays expand to {total / 1e9:.2f} GB; a recording is read "
                        f"back up to {MAX_BYTES / 1e9:.2f} GB")
    shapes = {}
    for name, ndim in _MEMBERS.items():
        info = infos.get(f"{name}.npy")
        if info is None:
            if name == "limb_qpos":
                continue
            raise DataError(source, name, "missing: not a famsim recording")
        if name in _TEXT and info.file_size > MAX_TEXT:
            raise DataError(source, name, f"{info.file_size} bytes; at most {MAX_TEXT}")
        with zf.open(info) as f:
            version = np.lib.format.read_magic(f)
            if version not in ((1, 0), (2, 0)):
                raise DataError(source, name, f"npy format {version} is not one numpy writes for famsim")
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, _, dtype = read(f)
        if math.prod(shape) * dtype.itemsize > info.file_size:  # numpy would allocate what it claims
            raise DataError(source, name, f"its header claims a {shape} array, more than the file holds")
        if len(shape) != ndim or (dtype.kind != "U" if name in _TEXT else dtype != np.float64):
            raise DataError(source, name, f"{dtype} array of shape {shape}; a recording has "
                            f"{'text' if name in _TEXT else 'float64'} of {ndim} dimension{'s' * (ndim != 1)}")
        shapes[name] = tuple(shape)
    return shapes
