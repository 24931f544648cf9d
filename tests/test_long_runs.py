"""Long runs: memory is the record's and no more, files and figures of a long run are those of a
short one, and a run too long to hold is refused before it starts."""

import dataclasses
import tracemalloc

import numpy as np
import pytest

from famsim.apps import cli
from famsim.apps.plots import THIN_POINTS, thin
from famsim.apps.runner import run_case
from famsim.config.paths import scene_path
from famsim.config.scene import load_scene
from famsim.model.checks import record_bytes
from famsim import records
from famsim.sim.simulation import Simulation


@pytest.fixture(scope="module")
def m5_z1():
    return load_scene(scene_path("paper_table1.yaml")).case("m5_z1")


def _lasting(case, seconds):
    return dataclasses.replace(case, sim=dataclasses.replace(case.sim, duration=seconds))


def test_a_run_grows_by_its_record_and_not_more(m5_z1, tmp_path):
    """Simulate, summarise, write the CSV and draw the figures of 10 s and 20 s runs (both long
    enough for the figures to draw thinned traces, whose cost does not grow): the peak of what
    Python allocates grows by the record's 8 bytes a column a tick (13 columns with the input and
    the sensors' noise), plus at most a third for the metrics' temporaries. Before the record went
    to numpy arrays, the CSV to chunks and the figures to thinned traces this was 240 B."""
    peaks = []
    assert m5_z1.controller.rate_hz * 10.0 > 4 * THIN_POINTS
    for seconds in (10.0, 10.0, 20.0):  # the first warms the caches
        case = _lasting(m5_z1, seconds)
        tracemalloc.start()
        run_case(case, tmp_path, tmp_path, figures=True, record=False)
        peaks.append((tracemalloc.get_traced_memory()[1], case.n_ticks))
        tracemalloc.stop()
    (a, na), (b, nb) = peaks[1], peaks[2]
    per_tick = (b - a) / (nb - na)
    own = record_bytes(m5_z1) / (m5_z1.n_ticks + 1)
    assert own == 8 * 13
    assert own * 0.9 < per_tick < own * 1.34, per_tick


def test_the_csv_is_written_in_chunks_byte_for_byte(m5_z1, tmp_path, monkeypatch):
    with Simulation(_lasting(m5_z1, 0.5)) as sim:
        rec = sim.run()
    records.write_csv(rec, tmp_path / "whole.csv")
    monkeypatch.setattr(records, "CSV_CHUNK", 7)  # 501 rows: 71 chunks and a short last one
    records.write_csv(rec, tmp_path / "chunked.csv")
    names, rows = records.table(rec)
    whole = (tmp_path / "whole.csv").read_text()
    assert (tmp_path / "chunked.csv").read_text() == whole
    assert whole.splitlines()[0] == ",".join(names) and len(whole.splitlines()) == 1 + len(rows)
    np.testing.assert_allclose(np.loadtxt(tmp_path / "chunked.csv", delimiter=",", skiprows=1), rows, rtol=1e-8)


def test_thinning_keeps_every_extreme_and_both_ends():
    """A long trace is drawn from each bucket's extremes: the global and every bucket's minimum and
    maximum survive (a spike one sample wide included), and so do the first and last samples."""
    t = np.linspace(0.0, 600.0, 600_001)
    y = np.sin(2 * np.pi * 3.0 * t) * np.exp(-t / 200.0)
    y[123_457] = 5.0  # a one-sample spike
    z = np.cos(t)
    tt, yy, zz = thin(t, y, z, n=1000)
    assert len(tt) <= 1000 * 5 + 1 and tt[0] == t[0] and tt[-1] == t[-1]
    assert yy.max() == 5.0 and yy.min() == y.min() and zz.max() == z.max() and zz.min() == z.min()
    assert np.all(np.diff(tt) > 0)
    b = len(t) // 1000
    for k in (0, 417, 999):  # each bucket's envelope
        seg = slice(k * b, (k + 1) * b)
        inside = (tt >= t[seg][0]) & (tt <= t[seg][-1])
        assert yy[inside].max() == y[seg].max() and yy[inside].min() == y[seg].min()
    short = np.arange(10.0)
    assert all(a is b for a, b in zip(thin(short, short), (short, short), strict=True))


def test_a_run_too_long_to_hold_is_refused_before_it_starts(tmp_path, monkeypatch, capsys):
    """An hour at 10 kHz would hold 3.7 GB: one line with the allowed length, exit 2, nothing made."""
    monkeypatch.chdir(tmp_path)
    code = cli.main(["run", str(scene_path("paper_table1.yaml")), "--case", "m5_z1", "--set",
                     "sim.duration=3600", "--set", "controller.rate_hz=10000", "--set", "sim.timestep=1e-4",
                     "--out", "out"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "sim.duration: 3600 s at controller.rate_hz 10000 records 3.6e+07 ticks, 3.74 GB in memory" in err
    assert "(sim.duration <= 1032 s at this rate)" in err
    assert list(tmp_path.iterdir()) == []
