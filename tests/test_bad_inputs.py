"""Bad input, as a careless or hostile user writes it, ends in one line naming the file, the key
and what is allowed, with exit 2, before any case runs and in bounded time and memory.

Most cases go through ``famsim.apps.cli.main`` in this process (the console script's own path);
the ones that used to hang or recurse run as ``python -m famsim`` with a timeout, so that a
regression fails instead of stalling the suite.
"""

from __future__ import annotations

import dataclasses
import io
import itertools
import json
import struct
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pytest

from famsim.apps import budget
from famsim.apps.cli import main
from famsim.config.paths import data_root
from famsim.config.scene import CaseConfig, SimConfig, load_scene
from famsim.records import COLUMNS, MAX_BYTES, Record, save_recording

ARM = data_root() / "mjcf" / "loads" / "arm_1dof.xml"
LIMB = f"{{type: mjcf, file: {ARM}, origin: fam_origin, insertion: fam_insertion}}"
PLUGIN = textwrap.dedent("""
    class Boom:
        def __init__(self, mu_fams, prm, supply):
            raise RuntimeError("boom")

        def commands(self, force, eps):
            return []

    class NoCommands:
        def __init__(self, mu_fams, prm, supply):
            self.active = 1
""")
NO_JOINT = """<mujoco><worldbody><site name="o" pos="0 0 1"/>
  <body name="b" pos="0 0 0.8"><geom type="sphere" size="0.05" mass="1"/><site name="i"/></body>
</worldbody></mujoco>"""
# The FAM's two ends on the same body: a joint moves the limb but never the FAM.
RIGID_PATH = """<mujoco><worldbody>
  <body name="b" pos="0 0 0.8"><joint name="j" type="hinge" axis="0 1 0"/>
    <geom type="sphere" size="0.05" mass="1"/><site name="o" pos="0 0 0.2"/><site name="i"/></body>
</worldbody></mujoco>"""


def famsim(*args, cwd=None, timeout=60):
    return subprocess.run([sys.executable, "-m", "famsim", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout, check=False)


def one_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err[-2000:]
    return lines[0]


def run_cli(capsys, *args) -> tuple[int, str]:
    """``famsim ARGS`` in this process: (exit code, its one stderr line)."""
    rc = main([*map(str, args)])
    return rc, one_line(capsys.readouterr().err)


def bundle_case(recruitment: str, joint: str = "elbow") -> str:
    return textwrap.dedent(f"""
        defaults:
          load: {LIMB}
          bundle: {{mu_fams: [2, 2], mu_pressure: hydraulic}}
          task: {{type: sine, joint: {joint}}}
        cases: [{{name: a, bundle: {{recruitment: '{recruitment}'}}}}]""")


# (scene text, key, words of the problem); files named in them are written beside the scene.
SCENES = {
    "no_module": (bundle_case("nosuchmodule:Cls"), "cases[0].bundle.recruitment",
                  "'nosuchmodule:Cls' cannot be loaded: ModuleNotFoundError: No module named 'nosuchmodule'"),
    "not_a_class": (bundle_case("os:system"), "cases[0].bundle.recruitment", "is a builtin_function_or_method, not a class"),
    "raising_class": (bundle_case("famsim_user_plugin:Boom"), "cases[0].bundle.recruitment",
                      "(mu_fams, fam_params, supply) raised RuntimeError: boom"),
    "no_commands": (bundle_case("famsim_user_plugin:NoCommands"), "cases[0].bundle.recruitment",
                    "has no commands() (needs commands())"),
    "recruitment_without_task": ("cases: [{name: a, bundle: {mu_fams: [2, 2], recruitment: orderly}}]",
                                 "cases[0].bundle.recruitment", "'orderly' recruits MUs for a joint-angle task"),
    "no_such_joint": (bundle_case("all", joint="knee"),
                      "cases[0].task.joint", f"'knee' is not a joint of {ARM}; its joints: elbow"),
    "limb_without_joint": ("cases: [{name: a, load: {type: mjcf, file: nojoint.xml, origin: o, insertion: i}}]",
                           "cases[0].load.file", "the limb has no joint: nothing for the FAM to move"),
    "fam_moves_nothing": ("cases: [{name: a, load: {type: mjcf, file: rigid.xml, origin: o, insertion: i}}]",
                          "cases[0].load.insertion", "does not change length as any joint moves"),
    "no_such_site": (f"cases: [{{name: a, load: {LIMB.replace('fam_origin', 'nosite')}}}]",
                     "cases[0].load", f"{ARM}: site 'nosite': no such site"),
    "long_case_name": (f"cases: [{{name: {'a' * 300}}}]", "cases[0].name",
                       "is 300 characters long; allowed: at most 64"),
    "name_not_a_file_name": ("cases: [{name: ../x}]", "cases[0].name", "use letters, digits, _ and -"),
    "int_past_float": (f"cases: [{{name: a, load: {{m: {'9' * 400}}}}}]", "cases[0].load.m", "is too large for a number"),
    "int_past_python": (f"cases: [{{name: a, load: {{m: {'9' * 5000}}}}}]", "line 1", "not a usable value"),
    "huge_seed": (f"cases: [{{name: a, sensors: {{seed: {'9' * 400}}}}}]", "cases[0].sensors.seed", "out of range"),
    "exponent_past_float": ("cases: [{name: a, load: {m: 1e400}}]", "cases[0].load.m", "inf is out of range"),
    "self_alias": ("description: &a [*a]\ncases: [{name: a}]", "line 1", "a YAML alias that contains itself"),
    "quoted_number_stays_text": ("cases: [{name: a, pressure: {value: '2.0e5'}}]", "cases[0].pressure.value",
                                 "'2.0e5' is a str; expected float"),
    "long_unknown_key": (f"cases: [{{name: a, {'k' * 1000}: 1}}]", "cases[0]." + "k" * 57 + "...", "unknown key"),
    "hours_of_work": ("cases: [{name: a, sim: {timestep: 1e-8, duration: 3.0}}]", "cases[0]",
                      "about 25 min of simulation (3e+08 physics steps), over the 10 min allowed without --yes"),
    "profile_too_big": ("cases: [{name: a, pressure: {type: profile, file: big.csv}}]", "cases[0].pressure.file",
                        "60000000 bytes; a pressure profile is at most 50000000 bytes"),
}


@pytest.mark.parametrize("name", SCENES)
def test_bad_scene_ends_in_one_line_before_any_run(tmp_path, capsys, monkeypatch, name):
    body, key, problem = SCENES[name]
    (tmp_path / "famsim_user_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))  # where `python -m famsim` finds it: the current folder
    (tmp_path / "nojoint.xml").write_text(NO_JOINT)
    (tmp_path / "rigid.xml").write_text(RIGID_PATH)
    with open(tmp_path / "big.csv", "wb") as f:  # sparse: 60 MB that take no disk
        f.truncate(60_000_000)
    scene = tmp_path / "bad.yaml"
    scene.write_text(body + "\n")
    out = tmp_path / "out"
    rc, line = run_cli(capsys, "run", scene, "--out", out)
    assert rc == 2
    assert line.startswith(f"famsim: error: {scene}: {key}: "), line
    assert problem in line
    assert len(line) < 400
    assert not out.exists()


def test_a_plugin_in_the_current_folder_is_refused_as_the_user_meets_it(tmp_path):
    (tmp_path / "famsim_user_plugin.py").write_text(PLUGIN)
    (tmp_path / "s.yaml").write_text(bundle_case("famsim_user_plugin:Boom"))
    r = famsim("run", "s.yaml", "--out", "out", cwd=tmp_path)
    assert r.returncode == 2
    assert one_line(r.stderr) == ("famsim: error: s.yaml: cases[0].bundle.recruitment: "
                                  "Boom(mu_fams, fam_params, supply) raised RuntimeError: boom")
    assert not (tmp_path / "out").exists()


def _bomb(levels: int = 9) -> list[str]:
    """&a [x x 9], &b [*a x 9], ...: 9^levels values from a few hundred bytes."""
    names = "abcdefghijklmnop"[:levels]
    items = [f"- &{names[0]} [{', '.join(['x'] * 9)}]"]
    items += [f"- &{n} [{', '.join([f'*{p}'] * 9)}]" for p, n in itertools.pairwise(names)]
    return items


HANGS = {  # each hung, recursed or read forever before
    "alias_bomb_quoted_in_an_error": (
        "description:\n" + textwrap.indent("\n".join(_bomb()), "  ") + "\ncases: [{name: a}]", "description",
        "expands to 490329055 values through YAML aliases (*name); a scene holds at most 100000"),
    "alias_bomb_in_a_number": ("cases:\n  - name: a\n    load:\n      m:\n" + textwrap.indent("\n".join(_bomb()), "        "),
                               "cases[0].load.m", "expands to 490329055 values"),
    "nested_5000_deep": ("cases: " + "[" * 5000 + "]" * 5000, "line 1", "not valid YAML (nested deeper than 50 levels)"),
    "profile_from_dev_zero": ("cases: [{name: a, pressure: {type: profile, file: /dev/zero}}]", "cases[0].pressure.file",
                              "/dev/zero: not a regular file"),
}


@pytest.mark.parametrize("name", HANGS)
def test_input_that_hung_or_recursed_ends_at_once(tmp_path, name):
    body, key, problem = HANGS[name]
    scene = tmp_path / "s.yaml"
    scene.write_text(body + "\n")
    r = famsim("run", scene, "--out", tmp_path / "out", timeout=60)
    assert r.returncode == 2
    line = one_line(r.stderr)
    assert line.startswith(f"famsim: error: {scene}: {key}: ") and problem in line, line


def test_a_scene_that_is_not_utf8_names_the_file_and_line(tmp_path, capsys):
    scene = tmp_path / "latin1.yaml"
    scene.write_bytes("name: s\ndescription: 'caf\xe9'\ncases: [{name: a}]\n".encode("latin-1"))
    assert run_cli(capsys, "run", scene) == (
        2, f"famsim: error: {scene}: line 2: not UTF-8 text (byte 0xe9); save the file as UTF-8")


def test_an_unreadable_or_oversized_scene_is_one_line(tmp_path, capsys, monkeypatch):
    scene = tmp_path / "s.yaml"
    scene.write_text("# padding\n" * 100_001 + "cases: [{name: a}]\n")
    assert run_cli(capsys, "run", scene) == (
        2, f"famsim: error: {scene}: 1000029 bytes; a scene file is at most 1000000 bytes")
    scene.write_text("cases: [{name: a}]\n")

    def refuse(self):  # tests run as root, who can read a chmod 000 file
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", refuse)
    assert run_cli(capsys, "run", scene) == (2, f"famsim: error: {scene}: cannot be read (Permission denied)")
    assert run_cli(capsys, "run", tmp_path) == (2, f"famsim: error: {tmp_path}: not a regular file")


def test_exponents_without_a_sign_or_dot_are_the_numbers_they_mean(tmp_path):
    """YAML 1.1 reads 1.0e6 and 1e-4 as strings; a scene means numbers."""
    scene = tmp_path / "s.yaml"
    scene.write_text("cases: [{name: a, sim: {timestep: 1e-4, duration: 2E0},"
                     " pressure: {value: 2.0e5}, controller: {kp: 6.5e3}}]\n")
    (c,) = load_scene(scene).cases
    assert (c.sim.timestep, c.sim.duration, c.pressure.value, c.controller.kp) == (1e-4, 2.0, 2e5, 6500.0)
    assert c.substeps == 10


def test_work_past_the_limit_needs_yes(tmp_path, capsys, monkeypatch):
    """The estimate is printed up front; past the limit the run is refused, --yes runs it."""
    scene = tmp_path / "s.yaml"
    scene.write_text("cases: [{name: a, sim: {duration: 0.2}}]\n")
    # 0.05 s a run + 200 ticks of 5 steps (5 us) and their 20 us = 0.059 s
    monkeypatch.setattr(budget, "LIMIT_S", 0.05)
    rc, line = run_cli(capsys, "run", scene, "--out", tmp_path / "out")
    assert rc == 2 and not (tmp_path / "out").exists()
    assert line == (f"famsim: error: {scene}: cases[0]: about 0.059 s of simulation (1e+03 physics steps), "
                    "over the 0.05 s allowed without --yes (this one: 0.2 s at sim.timestep 0.0002 s, "
                    "controller.rate_hz 1000); pass --yes to run it anyway")
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--yes"]) == 0
    assert capsys.readouterr().out.startswith("famsim: about 0.059 s of simulation (1e+03 physics steps)\n")
    assert (tmp_path / "out" / "summary.json").is_file()


@pytest.mark.parametrize("where, problem", [
    ("nowhere/run.mp4", "cannot write: the folder {tmp}/nowhere/ does not exist"),
    (".", "is a folder; name the video file, e.g. run.mp4")])
def test_a_video_that_cannot_be_written_is_refused_before_the_run(tmp_path, capsys, where, problem):
    """The video is made after the run: a target famsim could not write is refused first, with
    one line, exit 2 and no run folder."""
    scene = tmp_path / "s.yaml"
    scene.write_text("cases: [{name: a, sim: {duration: 0.2}}]\n")
    target = tmp_path / where
    rc, line = run_cli(capsys, "run", scene, "--video", target, "--out", tmp_path / "out")
    assert rc == 2 and not (tmp_path / "out").exists()
    assert line == f"famsim: error: {target}: {problem.format(tmp=tmp_path)}"


def test_a_sweep_grid_of_millions_is_refused_before_it_is_expanded(tmp_path, capsys):
    scene = tmp_path / "s.yaml"
    scene.write_text("cases: [{name: a, sim: {duration: 0.2}}, {name: b, sim: {duration: 0.2}}]\n")
    rc, line = run_cli(capsys, "sweep", scene, "--set", "controller.kp=1000:2000:2000000",
                       "--set", "load.m=5,6", "--workers", "2", "--out", tmp_path / "sw")
    assert rc == 2 and not (tmp_path / "sw").exists()
    # 8e6 runs of at least 0.05 s on 2 workers: 2e5 s = 55.6 h
    assert line == (f"famsim: error: {scene}: controller.kp, load.m: 8000000 runs (2000000 controller.kp "
                    "x 2 load.m per case), at least 55.6 h of simulation; allowed without --yes: "
                    "10000 runs and 10 min; pass --yes to run them anyway")


def test_a_sweep_of_a_few_long_runs_is_refused_with_its_estimate(tmp_path, capsys):
    scene = tmp_path / "s.yaml"
    scene.write_text("cases: [{name: a}]\n")
    rc, line = run_cli(capsys, "sweep", scene, "--set", "sim.timestep=1e-8,2e-8", "--workers", "2",
                       "--out", tmp_path / "sw")
    assert rc == 2 and not (tmp_path / "sw").exists()
    assert line.startswith(f"famsim: error: {scene}: sim.timestep=1e-08: about 18.8 min of simulation on 2 workers")


# ----------------------------------------------------------------------------- recordings


def _recording(path: Path, **replace) -> Path:
    """A recording of a 0.4 s case as save_recording writes it, some arrays replaced."""
    case = CaseConfig(name="t", sim=SimConfig(duration=0.4))
    rows = np.zeros((case.n_ticks + 1, len(COLUMNS)))
    save_recording(path, case, Record(rows, False), 1e-3)
    if replace:
        arrays = dict(np.load(path))
        np.savez_compressed(path, **{**arrays, **replace})
    return path


def _deflate(data: bytes) -> bytes:
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    return c.compress(data) + c.flush()


def _zip(path: Path, members: list[tuple[str, list[bytes], int, int]]) -> None:
    """A zip of (name, raw deflate pieces, size, crc32) written by hand: zipfile would spend
    seconds compressing gigabytes that are only zeros."""
    central = b""
    with open(path, "wb") as f:
        for name, pieces, size, crc in members:
            offset, n, csize = f.tell(), name.encode(), sum(map(len, pieces))
            f.write(struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 33, crc, csize, size, len(n), 0) + n)
            f.writelines(pieces)
            central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 33, crc, csize, size,
                                   len(n), 0, 0, 0, 0, 0, offset) + n
        start = f.tell()
        f.write(central + struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members),
                                      len(central), start, 0))


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def _zip_bomb(path: Path, gigabytes: float = 2.5) -> Path:
    """A recording whose data.npy is gigabytes of zeros in ~1/1000 of that: deflate blocks of
    zeros, each ended by a full flush so that every block is the same bytes."""
    block_rows = 2**18
    chunk = bytes(block_rows * len(COLUMNS) * 8)
    n_blocks = int(gigabytes * 1e9 / len(chunk)) + 1
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": "<f8", "fortran_order": False,
                                                "shape": (n_blocks * block_rows, len(COLUMNS))})
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    pieces = [comp.compress(head.getvalue()) + comp.flush(zlib.Z_FULL_FLUSH)]
    pieces += [comp.compress(chunk) + comp.flush(zlib.Z_FULL_FLUSH)] * n_blocks
    pieces.append(comp.flush())
    crc = zlib.crc32(head.getvalue())
    for _ in range(n_blocks):
        crc = zlib.crc32(chunk, crc)
    case = CaseConfig(name="t", sim=SimConfig(duration=0.4))
    small = {"columns": np.array(COLUMNS), "pressure": np.zeros(401), "dt": np.array(1e-3),
             "case": np.array(json.dumps(dataclasses.asdict(case)))}
    members = [(f"{k}.npy", [_deflate(_npy(v))], len(_npy(v)), zlib.crc32(_npy(v))) for k, v in small.items()]
    _zip(path, [("data.npy", pieces, len(head.getvalue()) + n_blocks * len(chunk), crc), *members])
    return path


def test_a_zip_bomb_recording_is_refused_before_it_is_read(tmp_path, capsys):
    bomb = _zip_bomb(tmp_path / "bomb.npz")
    assert bomb.stat().st_size < 3e6  # 2.5 GB of data.npy in under 3 MB
    rc, line = run_cli(capsys, "view", "--replay", bomb)
    assert rc == 2
    assert line.startswith(f"famsim: error: {bomb}: its arrays expand to 2.5")  # GB, from the zip directory
    assert line.endswith(f" GB; a recording is read back up to {MAX_BYTES / 1e9:.2f} GB")


N = len(COLUMNS)
WRONG_ARRAYS = {
    "too_few_columns": ({"data": np.zeros((401, N - 1))}, "data",
                        f"shape (401, {N - 1}); a recording of 401 rows (at least 2) has (401, {N})"),
    "rows_not_of_its_case": ({"data": np.zeros((100, N)), "pressure": np.zeros(100)}, "data",
                             "100 rows at dt = 0.001 s; its case runs 401 rows at 0.001 s"),
    "pressure_rows": ({"pressure": np.zeros(400)}, "pressure", "shape (400,); a recording of 401 rows (at least 2) has (401,)"),
    "float32": ({"data": np.zeros((401, N), dtype=np.float32)}, "data", f"float32 array of shape (401, {N})"),
    "one_dimension": ({"data": np.zeros(401)}, "data", "float64 array of shape (401,); a recording has float64 of 2 dimensions"),
    "odd_limb_columns": ({"limb_qpos": np.zeros((401, 3))}, "limb_qpos", "shape (401, 3); a recording of 401 rows (at least 2) has (401, 4)"),
    "limb_without_limb": ({"limb_qpos": np.zeros((401, 2))}, "limb_qpos", "present without a limb load"),
    "other_columns": ({"columns": np.array(["t"] * N)}, "columns", "not a famsim recording of this version"),
    "bad_case": ({"case": np.array("{\"sim\": {\"duration\": -1}}")}, "case.sim.duration", "out of range"),
}


@pytest.mark.parametrize("name", WRONG_ARRAYS)
def test_a_recording_with_wrong_arrays_is_one_line(tmp_path, capsys, name):
    replace, key, problem = WRONG_ARRAYS[name]
    path = _recording(tmp_path / "r.npz", **replace)
    rc, line = run_cli(capsys, "view", "--replay", path)
    assert rc == 2
    assert line.startswith(f"famsim: error: {path}: {key}: ") and problem in line, line


def test_a_sound_recording_still_loads(tmp_path):
    from famsim.records import load_recording

    rec = load_recording(_recording(tmp_path / "r.npz"))
    assert rec["data"].shape == (401, len(COLUMNS)) and rec["dt"] == 1e-3 and rec["limb_qpos"] is None
