"""Output folders and signals as a user meets them: famsim writes only into folders it made,
replaces one only as a whole, leaves nothing half-written, and ends like Ctrl-C on SIGTERM/SIGHUP."""

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from famsim.apps import cli, outputs, plots
from famsim.apps.outputs import MARKER, default_out, deferred_signals, safe_name
from famsim.apps.runner import run_scene
from famsim.config.scene import load_scene

TWO = textwrap.dedent("""
    name: {name}
    defaults:
      sim: {{duration: {duration}}}
    cases:
      - {{name: a, load: {{m: 5.0}}}}
      - {{name: b, load: {{m: 7.0, k: 175.0}}{b_sim}}}
""")


def scene(tmp_path, name="two", duration=0.2, b_duration=None, file="two.yaml") -> Path:
    path = tmp_path / file
    b_sim = f", sim: {{duration: {b_duration}}}" if b_duration else ""
    path.write_text(TWO.format(name=json.dumps(name), duration=duration, b_sim=b_sim))
    return path


def famsim(*args, cwd):
    return subprocess.run([sys.executable, "-m", "famsim", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


@pytest.fixture
def refused(monkeypatch, capsys):
    """famsim's entry point in this process (a refusal needs no fresh interpreter) from folder
    ``cwd``: it must exit 2 with one stderr line, returned."""
    def call(cwd, *args) -> str:
        monkeypatch.chdir(cwd)
        capsys.readouterr()
        code = cli.main([str(a) for a in args])
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.count("\n") == 1 and err.startswith("famsim: error: "), err
        return err.strip()
    return call


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too) with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_safe_name_keeps_a_name_to_one_harmless_component():
    assert safe_name("paper_table1") == "paper_table1"
    assert safe_name("../../x") == "_._x"
    assert safe_name("/some/dir") == "_some_dir"
    assert safe_name("..") == "scene" and safe_name("") == "scene"
    assert safe_name(".hidden") == "hidden"
    assert safe_name("Kp 6000 (ü)") == "Kp_6000____"
    assert safe_name("n" * 300) == "n" * 80
    assert default_out("../x", "a", None) == Path("runs/_x__a")  # a run of one case has its own folder
    assert default_out("t", None, "pi_ff", suffix="_sweep") == Path("runs/t__pi_ff_sweep")


@pytest.mark.parametrize("name, folder", [("../../escape", "_._escape"), ("/abs/dir", "_abs_dir"),
                                          ("n" * 300, "n" * 80)])
def test_the_default_folder_is_the_safe_scene_name_under_runs(tmp_path, name, folder):
    work = tmp_path / "work"
    work.mkdir()
    path = scene(tmp_path, name=name)
    r = famsim("run", path, cwd=work)
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(tmp_path)) == ["two.yaml", "work"]  # nothing beside runs/, nothing above
    assert os.listdir(work) == ["runs"] and os.listdir(work / "runs") == [folder]
    mark = json.loads((work / "runs" / folder / MARKER).read_text())
    assert mark["kind"] == "run" and mark["scene"] == name and mark["cases"] == ["a", "b"]


def test_a_folder_famsim_did_not_make_is_refused_and_untouched(tmp_path, refused):
    path = scene(tmp_path)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    before = tree(tmp_path)
    assert f"{mine}: is not empty and famsim did not make it (no {MARKER})" in refused(
        tmp_path, "run", path, "--out", mine)
    assert f"{mine}: is not empty" in refused(tmp_path, "sweep", path, "--set", "load.m=5,6", "--out", mine)
    assert tree(tmp_path) == before and sorted(os.listdir(tmp_path)) == ["mine", "two.yaml"]


def test_a_plain_file_as_out_is_refused_and_not_moved(tmp_path, refused):
    path = scene(tmp_path)
    (tmp_path / "notes.txt").write_text("keep me")
    assert refused(tmp_path, "run", path, "--out", "notes.txt") == (
        "famsim: error: notes.txt: exists and is not a folder; choose another --out")
    assert sorted(os.listdir(tmp_path)) == ["notes.txt", "two.yaml"]
    assert (tmp_path / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize("out", [".", ".."])
def test_the_current_folder_or_one_above_is_refused(tmp_path, refused, out):
    work = tmp_path / "work"
    work.mkdir()
    path = scene(tmp_path)
    for command in (["run"], ["sweep", "--set", "load.m=5,6"]):
        assert refused(work, *command, path, "--out", out) == (
            f"famsim: error: {out}: is the current folder or one above it; name a folder for the output")
    assert sorted(os.listdir(tmp_path)) == ["two.yaml", "work"] and os.listdir(work) == []


def test_a_long_out_name_is_one_line(tmp_path, refused):
    path = scene(tmp_path)
    assert refused(tmp_path, "run", path, "--out", "x" * 300) == (
        f"famsim: error: {'x' * 300}: cannot write: File name too long")
    assert os.listdir(tmp_path) == ["two.yaml"]


def test_an_empty_folder_is_used(tmp_path):
    path = scene(tmp_path)
    (tmp_path / "empty").mkdir()
    assert famsim("run", path, "--out", "empty", cwd=tmp_path).returncode == 0
    assert sorted(os.listdir(tmp_path / "empty")) == [MARKER, "a.csv", "a.png", "b.csv", "b.png",
                                                      "overview.png", "summary.json"]
    assert sorted(os.listdir(tmp_path)) == ["empty", "two.yaml"]


def test_a_run_on_two_workers_writes_the_bytes_of_a_serial_one(tmp_path, monkeypatch):
    """Each worker draws its cases' figures on artists it made for the first one (and its panel of
    the overview): a figure must not depend on which figures its process drew before it. Case c
    alone, on fresh artists, first; then the scene on two workers (their artists made there, as
    this process has none yet); then serially, here, c after a longer a and b."""
    path = scene(tmp_path, duration=0.3, b_duration=0.6)
    path.write_text(path.read_text() + "  - {name: c, load: {m: 6.0, k: 150.0, zeta: 1.0}, sim: {duration: 0.4}}\n")
    sc = load_scene(path)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)  # two workers on a one-core runner too
    plots._template.cache_clear()
    run_scene(sc, tmp_path / "parallel", workers=2)
    run_scene(sc, tmp_path / "c_only", cases=[sc.case("c")], workers=1)
    run_scene(sc, tmp_path / "serial", workers=1)
    serial, parallel = tree(tmp_path / "serial"), tree(tmp_path / "parallel")
    assert sorted(serial) == [MARKER, "a.csv", "a.png", "b.csv", "b.png", "c.csv", "c.png", "overview.png",
                              "summary.json"]
    summaries = [json.loads(t.pop("summary.json")) for t in (serial, parallel)]
    for s in summaries:  # the one thing that may differ: how long each took
        for e in s["cases"]:
            assert e.pop("wall_s") > 0 and e.pop("wall_desired_s") > 0
    assert summaries[0] == summaries[1] and serial == parallel
    assert tree(tmp_path / "c_only")["c.png"] == serial["c.png"]


def test_a_reader_that_leaves_stops_the_run_quietly_and_it_writes_nothing(tmp_path):
    """famsim run | head -1: the run stops at its next line, as SIGPIPE would end it (exit 141),
    with no traceback, and leaves no folder."""
    p = subprocess.Popen([sys.executable, "-m", "famsim", "run", scene(tmp_path)], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().startswith("famsim: about")
    p.stdout.close()
    assert p.wait(timeout=120) == 128 + signal.SIGPIPE
    assert p.stderr.read() == ""
    assert os.listdir(tmp_path) == ["two.yaml"]


def test_a_rerun_replaces_its_own_folder_whole(tmp_path):
    path = scene(tmp_path, duration=0.2)
    assert famsim("run", path, cwd=tmp_path).returncode == 0
    out = tmp_path / "runs" / "two"
    (out / "stale.txt").write_text("x")  # inside famsim's folder: goes with the folder
    path.write_text(path.read_text().replace("duration: 0.2", "duration: 0.3"))
    assert famsim("run", path, cwd=tmp_path).returncode == 0
    assert {e["sim_time_s"] for e in json.loads((out / "summary.json").read_text())["cases"]} == {0.3}
    assert "stale.txt" not in os.listdir(out)
    assert os.listdir(tmp_path / "runs") == ["two"]  # no hidden sibling left over


def test_a_single_case_run_keeps_the_whole_scene_run(tmp_path, refused):
    path = scene(tmp_path)
    assert famsim("run", path, cwd=tmp_path).returncode == 0
    whole = tree(tmp_path / "runs" / "two")
    r = famsim("run", path, "--case", "a", cwd=tmp_path)
    assert r.returncode == 0 and "-> runs/two__a/" in r.stdout
    assert tree(tmp_path / "runs" / "two") == whole
    assert sorted(os.listdir(tmp_path / "runs" / "two__a")) == [MARKER, "a.csv", "a.png", "overview.png",
                                                               "summary.json"]
    # Named explicitly, the whole run's folder may not be replaced by a run of one of its cases.
    assert refused(tmp_path, "run", path, "--case", "a", "--out", "runs/two") == (
        "famsim: error: runs/two: holds a famsim run of scene 'two' (cases a, b); "
        "a famsim run of scene 'two' (cases a) may not replace it: choose another --out")
    assert tree(tmp_path / "runs" / "two") == whole
    assert sorted(os.listdir(tmp_path / "runs")) == ["two", "two__a"]


def test_run_and_sweep_folders_do_not_replace_each_other(tmp_path, refused):
    path = scene(tmp_path)
    r = famsim("sweep", path, "--case", "a", "--set", "load.zeta=1,2", "--workers", "1", cwd=tmp_path)
    assert r.returncode == 0 and "-> runs/two__a_sweep/" in r.stdout, r.stderr
    sweep = tmp_path / "runs" / "two__a_sweep"
    before = tree(sweep)
    assert json.loads((sweep / MARKER).read_text())["kind"] == "sweep"
    assert "holds a famsim sweep of scene 'two'" in refused(tmp_path, "run", path, "--out", sweep)
    other = scene(tmp_path, name="other", file="other.yaml")
    line = refused(tmp_path, "sweep", other, "--set", "load.zeta=1", "--out", sweep)
    assert "holds a famsim sweep of scene 'two'; a famsim sweep of scene 'other' may not replace it" in line
    assert tree(sweep) == before
    # The same scene's sweep adds to its folder.
    r = famsim("sweep", path, "--case", "a", "--set", "load.zeta=1,2,3", "--workers", "1", cwd=tmp_path)
    assert r.returncode == 0 and "1 run done now, 2 reused" in r.stdout


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EACCES, errno.EROFS])
def test_a_failing_disk_ends_in_one_line_and_leaves_the_previous_run(tmp_path, monkeypatch, capsys, code):
    monkeypatch.chdir(tmp_path)
    path = scene(tmp_path)
    assert cli.main(["run", str(path), "--out", "out"]) == 0
    before = tree(tmp_path / "out")

    def write_csv(rec, dest):  # the disk fills (or turns read-only) at the second case's CSV
        if dest.name == "b.csv":  # (by name: the cases run in worker processes)
            raise OSError(code, os.strerror(code))
        dest.write_text("t\n")

    monkeypatch.setattr("famsim.apps.runner.write_csv", write_csv)
    capsys.readouterr()
    assert cli.main(["run", str(path), "--out", "out"]) == 2
    assert capsys.readouterr().err == f"famsim: error: out: cannot write: {os.strerror(code)}\n"
    assert sorted(os.listdir(tmp_path)) == ["out", "two.yaml"] and tree(tmp_path / "out") == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_ends_in_one_line(tmp_path, refused):
    path = scene(tmp_path)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert f"{locked / 'out'}: cannot write: Permission denied" in refused(
            tmp_path, "run", path, "--out", locked / "out")
        assert f"{locked}: cannot write: permission denied" in refused(tmp_path, "run", path, "--out", locked)
        assert os.listdir(locked) == []
    finally:
        locked.chmod(0o755)


def test_deferred_signals_deliver_after_the_block():
    reached = False
    with pytest.raises(KeyboardInterrupt):
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            reached = True  # the swap or clean-up this guards runs to its end
    assert reached
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _start(*args, cwd) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "famsim", *map(str, args)], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_ends_a_run_like_ctrl_c_and_leaves_the_previous_folder(tmp_path, sig):
    path = scene(tmp_path, b_duration=60.0)  # case b runs long enough to be interrupted
    previous = tmp_path / "out"  # an earlier run of this scene's cases
    previous.mkdir()
    outputs.write_mark(previous, outputs.Mark("run", "two", ("a", "b")))
    (previous / "summary.json").write_text("{}")
    before = tree(previous)
    p = _start("run", path, "--out", "out", cwd=tmp_path)
    while not p.stdout.readline().startswith("a "):  # case a is done, b is running
        assert p.poll() is None, p.stderr.read()
    p.send_signal(sig)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 128 + sig and err.strip() == (
        "famsim: interrupted (a run writes nothing; a sweep keeps its finished runs)")
    assert sorted(os.listdir(tmp_path)) == ["out", "two.yaml"] and tree(previous) == before


def _children(pid: int) -> list[int]:
    tasks = Path(f"/proc/{pid}/task").iterdir()  # a child belongs to the thread that started it
    return [int(c) for task in tasks for c in (task / "children").read_text().split()]


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


LEAD_PI = f"{Path(__file__).parents[1] / 'examples/plugins/lead_pi.py'}:LeadPI"


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads worker processes from /proc")
@pytest.mark.parametrize("pool", ["processes", "threads"])
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_ends_a_sweep_with_its_finished_runs_and_no_workers(tmp_path, sig, pool):
    """A plug-in controller's runs go to worker processes, compiled ones to threads (whose runs
    under way halt within a tick)."""
    path = scene(tmp_path)
    # One short run finishes first; the two workers are then 30 s (simulated) into the others.
    plugin = ["--set", f"controller.type={LEAD_PI}"] if pool == "processes" else []
    p = _start("sweep", path, "--case", "a", "--set", "sim.duration=0.2,30,30,30", *plugin, "--workers", "2",
               "--out", "sw", cwd=tmp_path)
    runs = tmp_path / "sw" / "runs"
    while not (runs.is_dir() and any(runs.glob("*.json"))):
        assert p.poll() is None, p.stderr.read()
        time.sleep(0.02)
    workers = _children(p.pid)
    t0 = time.monotonic()
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert time.monotonic() - t0 < 3.0  # the workers are stopped, not waited for
    assert p.returncode == 128 + sig and err.strip().endswith("famsim: interrupted (a run writes nothing; "
                                                              "a sweep keeps its finished runs)")
    assert len(workers) == (2 if pool == "processes" else 0)
    deadline = time.monotonic() + 2.0
    while any(map(_alive, workers)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(map(_alive, workers))
    (finished,) = runs.iterdir()
    assert json.loads(finished.read_text())["sim_time_s"] == 0.2
    rows = (tmp_path / "sw" / "results.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith("a,0.2,")
    assert sorted(os.listdir(tmp_path / "sw")) == [MARKER, "results.csv", "runs"]
    assert outputs.read_mark(tmp_path / "sw") == outputs.Mark("sweep", "two")
