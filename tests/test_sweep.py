"""Sweeps: value syntax, cartesian product with validation, resume, worker-count independence."""

import csv
import json
import subprocess
import sys

import pytest

from famsim.errors import SceneError
from famsim.config.scene import parse_scene
from famsim.apps.sweep import expand, run_sweep
from famsim.config.values import parse_sets, parse_values

SCENE = parse_scene({"name": "tiny", "defaults": {"sim": {"duration": 0.2}},
                     "cases": [{"name": "a", "load": {"m": 5.0}}, {"name": "b", "load": {"m": 7.0, "k": 175.0}}]},
                    "tiny.yaml")


def test_value_syntax():
    assert parse_values("1,2.5,pi_ff,null") == [1, 2.5, "pi_ff", None]
    assert parse_values("1000:2000:3") == [1000.0, 1500.0, 2000.0]
    with pytest.raises(ValueError):
        parse_values("1:2:x")


def test_expand_is_the_validated_cartesian_product():
    runs = expand(SCENE, parse_sets(["controller.kp=4000,6000", "load.zeta=1:2:3"]))
    assert len(runs) == 2 * 2 * 3
    assert {(c.name, c.controller.kp, c.load.zeta) for c, _ in runs} == {
        (n, kp, z) for n in "ab" for kp in (4000.0, 6000.0) for z in (1.0, 1.5, 2.0)}
    with pytest.raises(SceneError, match=r"--set: load.mass: unknown key; allowed: type, m, k, zeta"):
        expand(SCENE, parse_sets(["load.mass=1"]))
    with pytest.raises(SceneError, match=r"load.m: -1.0 is out of range"):
        expand(SCENE, parse_sets(["load.m=-1,2"]))
    with pytest.raises(SceneError, match="expected KEY=VALUES"):
        parse_sets(["controller.kp"])


def test_sweep_writes_results_resumes_and_ignores_worker_count(tmp_path):
    runs = expand(SCENE, parse_sets(["controller.type=pi,pi_ff"]))
    done, rows = run_sweep(runs, tmp_path / "w2", workers=2, progress=False)
    assert (done, rows) == (4, 4)
    with open(tmp_path / "w2" / "results.csv") as f:
        table = list(csv.DictReader(f))
    assert [r["case"] for r in table] == ["a", "a", "b", "b"]
    assert {"controller.type", "emulation.nrmse", "desired.x_ss", "actual.overshoot_pct"} <= set(table[0])
    assert float(table[1]["emulation.nrmse"]) < float(table[0]["emulation.nrmse"])  # pi_ff beats pi
    assert run_sweep(runs, tmp_path / "w2", workers=2, progress=False) == (0, 4)  # nothing redone
    run_sweep(runs, tmp_path / "w1", workers=1, progress=False)
    for path in (tmp_path / "w2" / "runs").iterdir():
        a, b = json.loads(path.read_text()), json.loads((tmp_path / "w1" / "runs" / path.name).read_text())
        for entry in (a, b):
            entry.pop("wall_s"), entry.pop("wall_desired_s")
        assert a == b  # bit-identical results whatever the worker count


def test_cli_sweep_errors_exit_2(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text("cases: [{name: a}]\n")
    r = subprocess.run([sys.executable, "-m", "famsim", "sweep", str(scene), "--set", "load.m=0"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.startswith("famsim: error: --set: load.m: 0") and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "famsim", "sweep", str(scene)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "nothing to sweep" in r.stderr


def test_a_diverging_run_is_a_result_not_a_crash(tmp_path):
    runs = expand(SCENE, parse_sets(["load.m=0.5,5", "load.zeta=0.1"]))[:2]  # 0.5 kg runs away
    done, rows = run_sweep(runs, tmp_path, workers=1, progress=False)
    with open(tmp_path / "results.csv") as f:
        table = {r["load.m"]: r for r in csv.DictReader(f)}
    assert (done, rows) == (2, 2)
    assert table["0.5"]["status"] == "diverged" and table["0.5"]["emulation.nrmse"] == ""
    assert table["5"]["status"] == "ok" and float(table["5"]["emulation.nrmse"]) > 0


def test_ray_backend_gives_the_same_results_as_local_processes(tmp_path):
    ray = pytest.importorskip("ray")
    runs = expand(SCENE, parse_sets(["controller.type=pi_ff"]))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)  # a 2-CPU local cluster
    try:
        assert run_sweep(runs, tmp_path / "ray", progress=False, backend="ray") == (2, 2)
    finally:
        ray.shutdown()
    run_sweep(runs, tmp_path / "local", workers=2, progress=False)
    for path in (tmp_path / "ray" / "runs").iterdir():
        a = json.loads(path.read_text())
        b = json.loads((tmp_path / "local" / "runs" / path.name).read_text())
        for entry in (a, b):
            entry.pop("wall_s"), entry.pop("wall_desired_s")
        assert a == b


@pytest.mark.parametrize("name, runs", [("noise_filter", 60), ("envelope", 140), ("table3", 15)])
def test_built_in_study_scenes_expand_to_their_grids(name, runs):
    from famsim.config.paths import scene_path
    from famsim.config.scene import load_scene

    scene = load_scene(scene_path(f"studies/{name}.yaml"))
    assert len(expand(scene, scene.sweep, name)) == runs


TINY_YAML = """
name: tiny
defaults: {sim: {duration: 0.2}}
cases: [{name: a, load: {m: 5.0}}]
"""


def _sweep_cli(tmp_path, *args):
    import contextlib
    import io

    from famsim.apps.cli import main

    (tmp_path / "tiny.yaml").write_text(TINY_YAML)
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        status = main(["sweep", str(tmp_path / "tiny.yaml"), "--workers", "1", "--out", str(tmp_path / "sw"), *args])
    return status, text.getvalue()


def test_a_sweep_ends_with_its_best_runs_and_a_figure_of_the_metric(tmp_path):
    status, out = _sweep_cli(tmp_path, "--set", "controller.kp=2000,6000,12000")
    assert status == 0
    lines = out.splitlines()
    start = lines.index("best 3 of 3 runs by emulation.nrmse (smallest first):")
    best = lines[start + 1:start + 4]
    with open(tmp_path / "sw" / "results.csv") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: float(r["emulation.nrmse"]))
    for i, (line, row) in enumerate(zip(best, rows, strict=True), 1):  # the stiffest loop follows best
        assert line == (f"  {i}. a [controller.kp={float(row['controller.kp']):g}]  emulation.nrmse = "
                        f"{float(row['emulation.nrmse']):.4g}")
    assert best[0].startswith("  1. a [controller.kp=12000]")
    png = tmp_path / "sw" / "emulation.nrmse.png"
    assert f"wrote {png}" in out and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_two_swept_keys_make_a_heat_map_and_rank_takes_any_metric(tmp_path):
    import matplotlib.image

    status, out = _sweep_cli(tmp_path, "--set", "controller.kp=2000,12000", "--set", "controller.ki=0,30000",
                             "--rank", "tracking_delay_ms:max")
    assert status == 0
    assert "best 4 of 4 runs by tracking_delay_ms (largest first):" in out
    assert "  1. a [controller.kp=2000, controller.ki=" in out  # the softest loop lags most
    img = matplotlib.image.imread(tmp_path / "sw" / "tracking_delay_ms.png")
    assert img.shape[0] > 300 and img.shape[1] > 400
    status, _ = _sweep_cli(tmp_path, "--set", "controller.kp=2000", "--rank", "emulation.nrsme")
    assert status == 2  # refused before any run


def test_rank_orders_and_leaves_runs_without_a_value_last():
    from famsim.apps.ranking import Rank, best_lines

    runs = [(c, v) for c, v in expand(SCENE, parse_sets(["controller.kp=1,2,3"])) if c.name == "a"]
    entries = [{"status": "ok", "emulation": {"nrmse": 0.2}}, {"status": "diverged"},
               {"status": "ok", "emulation": {"nrmse": 0.1}}]
    done = [(c, v, e) for (c, v), e in zip(runs, entries, strict=True)]
    assert [e for _, _, e in Rank.parse(None).order(done)] == [entries[2], entries[0], entries[1]]
    assert [e for _, _, e in Rank.parse("emulation.nrmse:max").order(done)] == [entries[0], entries[2], entries[1]]
    text = best_lines(done, Rank.parse(None), most=5)
    assert text.splitlines()[0] == "best 2 of 3 runs by emulation.nrmse (smallest first):"
    assert text.splitlines()[-1] == "  (1 run without a value: diverged or undefined)"
    with pytest.raises(SceneError, match="--rank: x.y: unknown metric"):
        Rank.parse("x.y")


def _entries(folder):
    out = {}
    for path in (folder / "runs").iterdir():
        entry = json.loads(path.read_text())
        entry.pop("wall_s"), entry.pop("wall_desired_s")
        out[path.name] = entry
    return out


def test_compiled_sweeps_run_on_threads_with_the_rows_of_the_process_pool(tmp_path, monkeypatch):
    """Every run compiled: threads of this process (famsim.sim.batch), sharing simulations and
    twins, give the summaries of the process pool's separate runs at 1 and 2 threads."""
    import famsim.apps.sweep as sweep

    runs = expand(SCENE, parse_sets(["controller.kp=4000,8000", "controller.type=pi,pi_ff",
                                     "cylinder.model=full,fast"]))
    run_sweep(runs, tmp_path / "pool", workers=2, progress=False)  # to compare: below, in processes
    pool = {f"{sweep.run_id(c)}.json": e for c, e in sweep._local([c for c, _ in runs], 2)}
    for entry in pool.values():
        entry.pop("wall_s"), entry.pop("wall_desired_s")

    def no_pool(*_):
        raise AssertionError("a compiled sweep went to the process pool")

    monkeypatch.setattr(sweep, "_local", no_pool)
    for n in (1, 2):
        assert run_sweep(runs, tmp_path / f"t{n}", workers=n, progress=False) == (16, 16)
        assert _entries(tmp_path / f"t{n}") == pool
    with open(tmp_path / "t1" / "results.csv") as f1, open(tmp_path / "t2" / "results.csv") as f2:
        rows1, rows2 = list(csv.DictReader(f1)), list(csv.DictReader(f2))
    for r in (*rows1, *rows2):
        r.pop("wall_s")
    assert rows1 == rows2


def test_a_sweep_with_a_run_the_compiled_loop_cannot_take_uses_processes(tmp_path, monkeypatch):
    import famsim.apps.sweep as sweep

    from pathlib import Path

    lead = f"{Path(__file__).parents[1] / 'examples/plugins/lead_pi.py'}:LeadPI"
    runs = expand(SCENE, parse_sets([f"controller.type=pi,{lead}"]))[:2]
    used = []
    real = sweep._local
    monkeypatch.setattr(sweep, "_local", lambda todo, n: used.append(len(todo)) or real(todo, n))
    run_sweep(runs, tmp_path, workers=1, progress=False)
    assert used == [2]
