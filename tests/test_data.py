"""Recordings in: data specs, units, and bad data refused with one line, exit 2, nothing written."""

from __future__ import annotations

import numpy as np
import pytest

from famsim.apps.cli import main
from famsim.config.dataspec import UNITS, load_spec
from famsim.config.paths import scene_path
from famsim.measurements import data_spec, read_measurement

SCENE = str(scene_path("rig_id.yaml"))
HEADER = ["time", "valve", "lvdt", "force", "pa", "pfam"]
COLUMNS = {"t": ("time", "ms"), "u_cmd": ("valve", "%"), "x_act": ("lvdt", "mm"), "F_cell": ("force", "lbf"),
           "P_A": ("pa", "psi"), "P_fam": ("pfam", "kPa")}


def _table(n: int = 500) -> np.ndarray:
    t = np.arange(n) * 1.0  # ms
    s = np.sin(2 * np.pi * t / 200.0)
    return np.column_stack([t, 20 * s, 5 + 3 * s, 40 + 10 * s, 500 + 50 * s, 150 + 30 * s])


def _write(folder, rows: np.ndarray, columns: dict | None = None, header=HEADER, extra: str = "") -> str:
    np.savetxt(folder / "rec.csv", rows, delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    cols = columns or COLUMNS
    lines = ["file: rec.csv", "columns:"] + [f"  {k}: {{column: {c}, unit: \"{u}\"}}" for k, (c, u) in cols.items()]
    (folder / "rec.yaml").write_text("\n".join(lines) + "\n" + extra)
    return str(folder / "rec.yaml")


def test_units_convert_to_si(tmp_path):
    spec = load_spec(_write(tmp_path, _table()))
    assert spec.mode == "replay" and set(spec.fit) == {"x_act", "F_cell", "P_A"}
    m = read_measurement(spec, u_max=10.0)
    k = 50  # a quarter period: sin = 1
    assert m.t[k] == pytest.approx(0.05)
    assert m["u_cmd"][k] == pytest.approx(2.0)  # 20 % of 10 V
    assert m["x_act"][k] == pytest.approx(8e-3)
    assert m["F_cell"][k] == pytest.approx(50 * 4.4482216152605)
    assert m["P_A"][k] == pytest.approx(550 * 6894.757293168)
    assert m["P_fam"][k] == pytest.approx(180e3)
    assert UNITS["length"]["in"] == 0.0254 and UNITS["pressure"]["bar"] == 1e5


def test_a_famsim_csv_reads_with_no_spec(tmp_path):
    rows = _table()
    t = rows[:, 0] * 1e-3
    names = ["t", "x_des", "x_ref", "x_act", "F_cell", "P_A", "P_B", "u_cmd", "spool", "v_ref", "P_fam"]
    table = np.column_stack([t, rows[:, 2] * 1e-3, rows[:, 2] * 1e-3, rows[:, 2] * 1e-3, rows[:, 3],
                             np.full(len(t), np.nan), np.full(len(t), np.nan), rows[:, 1] / 10, rows[:, 1] / 10,
                             0 * t, rows[:, 5] * 1e3])
    np.savetxt(tmp_path / "m5.csv", table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    spec = data_spec(tmp_path / "m5.csv")
    m = read_measurement(spec, 10.0)
    # the reduced cylinder's empty chamber pressures drop out; u_cmd and P_fam are the inputs
    assert m.mode == "replay" and m.fit == ("x_act", "F_cell") and "P_A" not in m.signals
    assert m["x_act"][50] == pytest.approx(8e-3)


def _run_bad(capsys, tmp_path, spec: str, *extra: str) -> str:
    out = tmp_path / "out"
    rc = main(["fit", SCENE, "--data", spec, "--fit", "valve.c_v", "--out", str(out), *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists(), err
    assert len(err.splitlines()) == 1 and err.startswith("famsim: error: ")
    return err


def test_missing_or_misnamed_column(capsys, tmp_path):
    # the lab's names are long: the line lists them all (it cut them at 50 characters, hiding the one wanted)
    header = ["time", "valve", "fam_pressure_kpa", "load_cell_force_lbf", "cap_pressure_psi", "LVDT_mm"]
    err = _run_bad(capsys, tmp_path, _write(tmp_path, _table(), header=header))
    assert "columns.x_act: column 'lvdt' is not in the file; its columns are" in err
    assert repr(", ".join(header)) in err, err


def test_non_monotonic_and_duplicate_times(capsys, tmp_path):
    rows = _table()
    rows[200, 0] = rows[199, 0]
    assert "time repeats at row 202" in _run_bad(capsys, tmp_path, _write(tmp_path, rows))
    rows[200, 0] = rows[199, 0] - 5
    assert "time goes back at row 202" in _run_bad(capsys, tmp_path, _write(tmp_path, rows))


def test_nan_and_too_few_samples(capsys, tmp_path):
    rows = _table()
    rows[300, 3] = np.nan
    assert "column 'force' has no number at row 302" in _run_bad(capsys, tmp_path, _write(tmp_path, rows))
    assert "50 samples; a recording has at least 100" in _run_bad(capsys, tmp_path, _write(tmp_path, _table(50)))


@pytest.mark.parametrize("signal, unit, words", [
    ("P_A", "Pa", "peak 550 Pa is implausible for a pressure (unit Pa: kPa or bar or psi given as Pa?)"),
    ("x_act", "m", "peak 8 m is implausible for a length (unit m: mm or in given as m?)"),
    ("t", "s", "a median sample interval of 1 s is too coarse"),
])
def test_units_that_cannot_be_right(capsys, tmp_path, signal, unit, words):
    cols = dict(COLUMNS)
    cols[signal] = (cols[signal][0], unit)
    assert words in _run_bad(capsys, tmp_path, _write(tmp_path, _table(), cols))


def test_spec_errors(capsys, tmp_path):
    spec = _write(tmp_path, _table(), {**COLUMNS, "x_piston": ("lvdt", "mm")})
    assert "columns.x_piston: not a famsim signal" in _run_bad(capsys, tmp_path, spec)
    spec = _write(tmp_path, _table(), {**COLUMNS, "F_cell": ("force", "kg")})
    assert "'kg' is not a unit of force; use N, kN, lbf" in _run_bad(capsys, tmp_path, spec)
    spec = _write(tmp_path, _table(), extra="fit: [u_cmd]\n")
    assert "u_cmd is an input of a replay run" in _run_bad(capsys, tmp_path, spec)
    assert "no such recording" in _run_bad(capsys, tmp_path, str(tmp_path / "none.csv"))


def test_bad_fit_keys(capsys, tmp_path):
    spec = _write(tmp_path, _table())
    for key, words in (("valve.cv", "not a scene key: valve has no 'cv'; allowed: c_v,"),
                       ("valve.c_v=1e-7:2e-7", "bounds 1e-07:2e-07 exclude the start 5.61e-08"),
                       ("controller.type", "is not a number famsim can fit"),
                       ("fam.eps_fit[7]", "index 7 beyond its 4 entries")):
        out = tmp_path / "out"
        rc = main(["fit", SCENE, "--data", spec, "--fit", key, "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and not out.exists() and words in err, err
