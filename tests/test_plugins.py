"""Plug-in controllers and loads (``type: module:Class`` or ``file.py:Class`` with ``params``):
configuration, loading errors as a user meets them, the tick's semantics, the shipped examples
(examples/plugins/) in run, sweep, view and snapshots, and the desired twin of a plug-in load."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import json
import multiprocessing
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_replays_exactly, case
from famsim.apps import cli
from famsim.apps.sweep import run_one
from famsim.bridge import Command
from famsim.config.scene import LoadConfig, load_scene, with_overrides
from famsim.errors import PluginError, SceneError
from famsim.metrics.response import emulation_metrics
from famsim.model.parameters import fam_vector
from famsim.physics import fam
from famsim.sim.control import PositionController
from famsim.sim.loads import MassSpringDamper
from famsim.sim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
LEAD = f"{ROOT / 'examples/plugins/lead_pi.py'}:LeadPI"
STOP = f"{ROOT / 'examples/plugins/hard_stop_spring.py'}:HardStopSpring"
STOP_PARAMS = {"m": 5.0, "k": 125.0, "c": 50.0, "x_h": 0.005, "x_stop": 0.006}


def nrmse(rec) -> float:
    return emulation_metrics(rec["t"], rec["x_act"], rec["x_des"])["nrmse"]


def _scene(tmp_path, body: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


# ----------------------------------------------------------------------------- configuration


@pytest.mark.parametrize("section, key, problem", [
    ("controller: {type: pi, params: {kp: 1}}", "controller.params",
     "params are a plug-in's; controller.type 'pi' takes none"),
    ("controller: {type: 'm:C', params: {kp: {a: 1}}}", "controller.params.kp",
     "{'a': 1} is a dict; a parameter is a number, a string, true/false or a list of them"),
    ("controller: {type: 'm:C', params: {gains: [1, .nan]}}", "controller.params.gains[1]", "nan is not a finite number"),
    ("controller: {type: 'm:C', params: {dt: 0.1}}", "controller.params.dt", "famsim passes 'dt' itself; rename the parameter"),
    ("load: {type: 'm:C', params: {1x: 1}}", "load.params.1x", "a parameter name is an identifier (letters, digits, _)"),
    ("load: {type: 'm:C', params: [1]}", "load.params", "expected a mapping of parameter names to values, got [1]"),
    ("controller: {type: pid}", "controller.type",
     "'pid' is not allowed; use 'pi', 'pi_ff', 'replay', 'external', module:Class or file.py:Class"),
    ("load: {type: 'my load:Cls'}", "load.type", "'my load:Cls' is not allowed; use 'msd', 'mjcf', module:Class or file.py:Class"),
    ("load: {type: 'nowhere.py:Cls'}", "load.type", "nowhere.py: no such file"),
    ("bundle: {recruitment: 'nowhere.py:R'}", "bundle.recruitment", "nowhere.py: no such file"),
])
def test_plugin_keys_are_checked_when_the_scene_is_read(tmp_path, section, key, problem):
    path = _scene(tmp_path, f"cases:\n  - name: a\n    {section}\n")
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert str(err.value) == f"{path}: cases[0].{key}: {problem}"


def test_file_plugins_are_found_beside_their_scene(tmp_path, monkeypatch):
    (tmp_path / "lab").mkdir()
    (tmp_path / "lab/ctl.py").write_text("from famsim.sim.control import PositionController\n")
    path = _scene(tmp_path / "lab", "cases: [{name: a, controller: {type: ctl.py:Mine, params: {kp: 1.5, enabled: true, "
                                    "name: x, taps: [1, 2]}}}]\n")
    monkeypatch.chdir(tmp_path)  # not the scene's folder
    c = load_scene(path).cases[0]
    assert c.controller.type == f"{(tmp_path / 'lab/ctl.py').resolve()}:Mine"
    assert c.controller.params == {"kp": 1.5, "enabled": True, "name": "x", "taps": [1, 2]}


_BROKEN = {
    "missing": ("no_such_module_xyz:C", None,
                "'no_such_module_xyz:C' cannot be loaded: ModuleNotFoundError: No module named 'no_such_module_xyz'"),
    "not_a_class": ("c.py:C", "C = 3\n", "'{file}:C' is a int, not a class"),
    "raises": ("c.py:C", "class C:\n    def __init__(self, rig, **kw):\n        raise ValueError('kp < 0')\n"
               "    reset = command = state = set_state = print\n", "C(rig, **params) raised ValueError: kp < 0"),
    "no_methods": ("c.py:C", "class C:\n    def command(self, m):\n        return 0.0\n",
                   "'{file}:C' has no reset(), state(), set_state() (needs reset(), command(), state(), set_state())"),
    "import_raises": ("c.py:C", "1 / 0\n", "'{file}:C' cannot be loaded: ZeroDivisionError: division by zero"),
}


@pytest.mark.parametrize("kind", list(_BROKEN))
def test_a_broken_plugin_is_one_line_naming_the_scene_and_key(tmp_path, capsys, kind):
    spec, code, problem = _BROKEN[kind]
    if code is not None:
        (tmp_path / "c.py").write_text(code)
    path = _scene(tmp_path, f"cases: [{{name: a, controller: {{type: '{spec}'}}}}]\n")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    problem = problem.format(file=(tmp_path / "c.py").resolve())
    assert err == f"famsim: error: {path}: cases[0].controller.type: {problem}\n"
    assert not (tmp_path / "out").exists()


def test_a_load_plugin_given_an_unknown_parameter(tmp_path, capsys):
    path = _scene(tmp_path, f"cases: [{{name: a, load: {{type: '{STOP}', params: {{q: 1}}}}}}]\n")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (
        f"famsim: error: {path}: cases[0].load.type: HardStopSpring(dt=0.001, gravity, **params) raised TypeError: "
        "HardStopSpring.__init__() got an unexpected keyword argument 'q'\n")


# ----------------------------------------------------------------------------- the tick


class PiPlugin:
    """The built-in pi written against the plug-in protocol (it sees the whole Measurement)."""

    def __init__(self, rig, kp=6000.0, ki=30000.0):
        self.kp, self.ki, self.u_max = kp, ki, rig.u_max
        self.reset()

    def reset(self):
        self.integral = 0.0

    def state(self):
        return self.integral

    def set_state(self, s):
        self.integral = s

    def command(self, m):
        e = m.x_ref - m.x
        u = self.kp * e + self.ki * self.integral
        if -self.u_max < u < self.u_max or (u > 0.0) != (e > 0.0):
            self.integral += e * m.dt
        return u  # unsaturated: famsim saturates at +-u_max


class Scripted(PiPlugin):
    """A PI that also answers with what ``params`` ask: MU pressures, a shifted x_ref, a fault."""

    def __init__(self, rig, p_mu=None, x_shift=None, fail_at=-1, fault="raise", **gains):
        super().__init__(rig, **gains)
        self.p_mu, self.x_shift, self.fail_at, self.fault = p_mu, x_shift, fail_at, fault

    def command(self, m):
        u = super().command(m)
        if m.tick == self.fail_at:
            return {"raise": lambda: 1 / 0, "nan": lambda: float("nan"), "text": lambda: "ten"}[self.fault]()
        x_ref = None if self.x_shift is None else m.x_ref + self.x_shift
        return Command(u, None if self.p_mu is None else tuple(self.p_mu), x_ref)


def test_a_plugin_pi_is_the_builtin_pi_bit_for_bit():
    ref = Simulation(case(duration=0.4, sensors={"load_cell_noise": 0.5, "seed": 2})).run()
    rec = Simulation(case(duration=0.4, sensors={"load_cell_noise": 0.5, "seed": 2},
                          controller={"type": "test_plugins:PiPlugin"})).run()
    np.testing.assert_array_equal(rec.data, ref.data)
    assert rec.bridge is None


def test_mu_pressure_commands_reach_each_mu_from_the_next_tick():
    """A two-MU instant bundle: the plug-in's (100, 150) kPa reach the MUs of the rig from tick 1
    on (tick 0 measured the scene's input, 0 here); the record's input is the larger."""
    c = case(m=10.0, k=5000.0, zeta=2.0, duration=0.2, bundle={"mu_fams": [1, 2]}, pressure={"value": 0.0},
             controller={"type": "test_plugins:Scripted", "params": {"p_mu": [100e3, 150e3]}})
    rec = Simulation(c).run()
    assert np.all(rec.mu_pressure[0] == 0.0) and np.all(rec.mu_pressure[1:] == [100e3, 150e3])
    assert rec.pressure[0] == 0.0 and np.all(rec.pressure[1:] == 150e3)
    assert rec["x_des"][-1] > 1e-3  # the twin got them too: it contracted


def test_a_reported_x_ref_is_recorded_from_the_next_row():
    base = Simulation(case(duration=0.2, controller={"type": "test_plugins:PiPlugin"})).run()
    rec = Simulation(case(duration=0.2, controller={"type": "test_plugins:Scripted", "params": {"x_shift": 0.001}})).run()
    assert rec["x_ref"][0] == base["x_ref"][0]
    np.testing.assert_array_equal(rec["x_ref"][1:], base["x_ref"][1:] + 0.001)
    np.testing.assert_array_equal(rec["x_act"], base["x_act"])  # reported only: the valve is the same


@pytest.mark.parametrize("params, message", [
    ({"fail_at": 30}, r"controller 'test_plugins:Scripted' at t = 0\.0300 s \(tick 30\): command\(\) raised "
                      r"ZeroDivisionError: division by zero \(.*test_plugins\.py:\d+\)"),
    ({"fail_at": 30, "fault": "nan"}, r"controller 'test_plugins:Scripted' at t = 0\.0300 s \(tick 30\): returned a "
                                      r"non-finite command Command\(u=nan, p_mu=None, x_ref=None\)"),
    ({"fail_at": 5, "fault": "text"}, r".*\(tick 5\): returned 'ten': expected a number \(V\) or a famsim\.bridge\.Command"),
    ({"p_mu": [1e5, 1e5]}, r".*\(tick 0\): returned 2 MU pressures for 1 MU"),
])
def test_a_plugin_failing_mid_run_is_one_line(params, message):
    sim = Simulation(case(duration=0.2, controller={"type": "test_plugins:Scripted", "params": params}))
    with pytest.raises(PluginError, match=f"^{message}$"):
        sim.run()


class BadLoad:
    def __init__(self, dt, gravity, when=3):
        self.when, self.k = when, 0

    def reset(self):
        self.k = 0

    def step(self, force):
        self.k += 1
        return (0.0, 0.0, 0.0) if self.k < self.when else (float("inf"), 0.0, 0.0)

    def state(self):
        return self.k

    def set_state(self, s):
        self.k = s


def test_a_load_plugin_returning_non_finite_is_one_line():
    with pytest.raises(PluginError, match=r"^load 'test_plugins:BadLoad': step\(.*\) returned \(inf, 0\.0, 0\.0\): not finite$"):
        Simulation(case(duration=0.2, load={"type": "test_plugins:BadLoad"})).run()


def test_the_cli_ends_a_failing_plugin_with_exit_1(tmp_path, capsys):
    (tmp_path / "c.py").write_text("from test_plugins import Scripted as C\n")
    path = _scene(tmp_path, "defaults: {sim: {duration: 0.1}}\ncases: [{name: a, controller: {type: c.py:C, "
                            "params: {fail_at: 2}}}]\n")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"famsim: error: controller '{(tmp_path / 'c.py').resolve()}:C' at t = 0.0020 s (tick 2): "
                          "command() raised ZeroDivisionError") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- the desired twin


class MsdPlugin:
    """The built-in mass-spring-damper as a plug-in: its twin must converge to the built-in one."""

    def __init__(self, dt, gravity, m=5.0, k=125.0, zeta=1.0):
        self.inner = MassSpringDamper(m, k, LoadConfig(m=m, k=k, zeta=zeta).c, gravity, dt)

    def reset(self):
        self.inner.reset()

    def step(self, force):
        return self.inner.step(force)

    def state(self):
        return self.inner.state()

    def set_state(self, s):
        self.inner.set_state(s)


def test_a_plugin_loads_twin_converges_to_the_direct_coupled_system():
    """The plug-in twin (the load at the physics step under the FAM force) against the built-in
    MuJoCo twin of the same mass-spring-damper: the emulation is the same bit for bit, the
    desired responses differ by first-order terms that halve with h (measured: 0.27 % of the
    peak at h = 2e-4 s, 0.12 % at 1e-4 s; both tend to one limit)."""
    gaps = []
    for h in (2e-4, 1e-4):
        c = case(ctrl="pi_ff", duration=0.6, sim={"duration": 0.6, "timestep": h})
        ref = Simulation(c).run()
        rec = Simulation(with_overrides(c, load={"type": "test_plugins:MsdPlugin"})).run()
        np.testing.assert_array_equal(rec["x_act"], ref["x_act"])
        gaps.append(np.abs(rec["x_des"] - ref["x_des"]).max() / np.abs(ref["x_des"]).max())
    assert gaps[0] < 0.005 and 0.35 < gaps[1] / gaps[0] < 0.6


def test_the_hard_stop_example_obeys_its_force_balance():
    """The desired response of examples/plugins/hard_stop_spring.py settles where the FAM's
    pull equals weight + hardening spring + stop: past the stop, by the FAM force over k_stop."""
    c = case(ctrl="pi_ff", duration=2.0, load={"type": STOP, "params": STOP_PARAMS})
    rec = Simulation(c).run()
    x = rec["x_des"][-1]
    f_fam = fam.fam_force(c.pressure.value, x / c.fam.L0, fam_vector(c))
    p = STOP_PARAMS
    f_load = p["m"] * 9.81 + p["k"] * x * (1 + (x / p["x_h"]) ** 2) + 5e4 * (x - p["x_stop"])
    assert x > p["x_stop"] and abs(x - rec["x_des"][-100]) < 1e-6  # settled, on the stop
    assert f_fam == pytest.approx(f_load, rel=1e-3)
    assert nrmse(rec) < 0.01  # and the rig emulates it


# ----------------------------------------------------------------------------- the examples


def test_the_lead_pi_example_is_its_own_controller():
    """examples/plugins/lead_pi.py on the hardest Table 1 load: as good as pi_ff, not a copy."""
    ff = Simulation(case(ctrl="pi_ff", duration=1.0)).run()
    lead = Simulation(case(duration=1.0, controller={"type": LEAD, "params": {"kp": 6000.0}})).run()
    assert not np.array_equal(lead["u_cmd"], ff["u_cmd"])
    assert nrmse(lead) < 1.05 * nrmse(ff) < 0.01


def test_the_examples_replay_exactly_from_a_snapshot():
    assert_replays_exactly(Simulation(case(duration=0.6, controller={"type": LEAD},
                                           load={"type": STOP, "params": STOP_PARAMS})))


def test_the_shipped_example_scenes_read():
    for name in ("lead_pi.yaml", "hard_stop_spring.yaml"):
        scene = load_scene(ROOT / "examples/plugins" / name)
        assert all(":" in c.controller.type or ":" in c.load.type or c.controller.type == "pi_ff" for c in scene.cases)


def test_plugins_in_run_and_a_two_worker_sweep(tmp_path, capsys):
    path = _scene(tmp_path, f"""\
        name: plugged
        defaults:
          sim: {{duration: 0.3}}
          controller: {{type: '{LEAD}'}}
          load: {{type: '{STOP}', params: {json.dumps(STOP_PARAMS)}}}
        cases: [{{name: a}}]
        """)
    assert cli.main(["run", str(path), "--out", str(tmp_path / "run")]) == 0
    entry = json.loads((tmp_path / "run/summary.json").read_text())["cases"][0]
    assert entry["controller"]["type"] == LEAD and "params" not in entry["controller"]
    assert entry["load"] == {"type": STOP, "params": STOP_PARAMS}
    assert "LeadPI" in capsys.readouterr().out
    assert cli.main(["sweep", str(path), "--set", "controller.params.kp=5000,7000", "--set",
                     "load.params.x_stop=0.006", "--workers", "2", "--out", str(tmp_path / "sweep")]) == 0
    with open(tmp_path / "sweep/results.csv") as f:
        rows = {float(r["controller.params.kp"]): r for r in csv.DictReader(f)}
    assert set(rows) == {5000.0, 7000.0} and all(r["status"] == "ok" for r in rows.values())
    one = load_scene(path).cases[0]
    here = Simulation(with_overrides(one, controller={"params": {"kp": 7000}})).run()
    assert float(rows[7000.0]["emulation.nrmse"]) == pytest.approx(nrmse(here), rel=1e-12)


def test_a_fresh_worker_process_loads_a_file_plugin_by_its_path():
    """A spawned worker (no fork: it never saw the scene nor the module) runs the case from its
    absolute plug-in paths alone, to the same result."""
    c = case(duration=0.2, controller={"type": LEAD}, load={"type": STOP, "params": STOP_PARAMS})
    with cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        there = pool.submit(run_one, c).result(timeout=300)
    assert there["status"] == "ok"
    assert there["emulation"]["nrmse"] == nrmse(Simulation(c).run())


def test_the_view_runs_a_plugin_scene():
    from famsim.apps.view import LiveView  # viser: only here
    from test_viewer import Page

    scene = load_scene(ROOT / "examples/plugins/lead_pi.yaml")
    view = LiveView(scene, "m5_z1", port=0).start()
    page = Page(view.port)  # the run starts when a page connects
    try:
        end = time.time() + 30
        while view.source.sim.time < 0.05 and time.time() < end:
            time.sleep(0.05)
        sim = view.source.sim
        assert sim.time >= 0.05 and type(sim.controller.inner).__name__ == "LeadPI"
    finally:
        page.close()
        view.close()


def test_set_controller_keeps_a_plugin_until_its_type_or_params_change():
    sim = Simulation(case(duration=0.3, controller={"type": LEAD}))
    first = sim.controller
    sim.set_controller(dataclasses.replace(sim.case.controller, kp=1.0))  # the built-ins' gain: no change
    assert sim.controller is first
    sim.set_controller(dataclasses.replace(sim.case.controller, params={"kp": 1.0}))
    assert sim.controller is not first and sim.controller.inner.kp == 1.0
    sim.set_controller(dataclasses.replace(sim.case.controller, type="pi", params={}))
    assert isinstance(sim.controller, PositionController)


def test_with_a_task_the_recruitment_keeps_the_mu_pressures():
    c = load_scene(ROOT / "scenes/recruitment_arm.yaml").cases[0]
    c = dataclasses.replace(c, sim=dataclasses.replace(c.sim, duration=0.05))
    sim = Simulation(with_overrides(c, controller={"type": "test_plugins:Scripted", "params": {"p_mu": [1e5] * 3}}))
    with pytest.raises(PluginError, match=r"\(tick 0\): returned MU pressures, but the task's recruitment sets them$"):
        sim.run()


def test_a_sweep_refuses_a_swept_parameter_the_plugin_rejects_before_any_run(tmp_path, capsys):
    path = _scene(tmp_path, f"defaults: {{sim: {{duration: 0.2}}}}\ncases: [{{name: a, load: {{type: '{STOP}'}}}}]\n")
    assert cli.main(["sweep", str(path), "--set", "load.params.m=-1,5", "--workers", "2",
                     "--out", str(tmp_path / "sweep")]) == 2
    assert capsys.readouterr().err == (
        "famsim: error: --set: load.params.m=-1.load.type: HardStopSpring(dt=0.001, gravity, **params) raised "
        "ValueError: m and x_h must be > 0; k, c, k_stop, c_stop >= 0\n")
    assert not (tmp_path / "sweep").exists()


def test_scene_errors_survive_a_trip_from_a_worker_process():
    import pickle

    from famsim.errors import ModelError, OutputError

    for err in (SceneError("s.yaml", "cases[0].load.m", "bad"), ModelError("l.xml", "site 'a'", "none"),
                OutputError("out", "is not empty")):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
