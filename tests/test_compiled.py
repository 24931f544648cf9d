"""The compiled tick loop against the Python one: the same bits, the same end state, the same errors."""

import dataclasses

import mujoco
import numpy as np
import pytest

from conftest import case
from famsim.config.paths import scene_path
from famsim.config.scene import load_scene, with_overrides
from famsim.errors import DivergenceError
from famsim.sim import compiled
from famsim.sim.simulation import Simulation

NOISY = {"load_cell_noise": 0.5, "lvdt_noise": 5e-6, "filter_hz": 60.0, "seed": 7}


def _both(c, **kw):
    """The Python run and the compiled run of a case, and their simulations."""
    py, cc = Simulation(c, compiled=False, **kw), Simulation(c, **kw)
    assert py._compiled is None and cc._compiled is not None
    return py, py.run(), cc, cc.run()


def _assert_same(a, b):
    np.testing.assert_array_equal(a.data, b.data)
    assert a.hit_end_stop == b.hit_end_stop


@pytest.mark.parametrize("name, ctrl, sensors", [
    ("m5_z1", "pi", {}), ("m5_z1", "pi_ff", NOISY), ("m6_z2", "pi", NOISY), ("m7_z5", "pi_ff", {}),
    ("m7_z1", "pi_ff", {"filter_hz": 40.0, "tare": False}),
])
@pytest.mark.parametrize("cylinder", ["full", "reduced", "fast"])
def test_table1_cases_give_the_same_bits_on_both_loops(table1, name, ctrl, sensors, cylinder):
    c = next(c for c in table1.cases if c.name == name)
    c = with_overrides(c, controller={"type": ctrl}, sensors=sensors, cylinder={"model": cylinder})
    _, a, _, b = _both(c)
    _assert_same(a, b)
    assert np.isnan(b["P_A"]).all() == (cylinder != "full")


@pytest.mark.parametrize("sections", [
    {"controller": {"kp": 30000.0}},  # deep in saturation: the anti-windup branch
    {"sensors": {"load_cell_full_scale": 100.0}},  # the load cell clips at its range
    {"ctrl": "pi_ff", "controller": {"ff_lead_s": 0.01, "rate_hz": 2500.0}},
    {"zeta": 0.3, "pressure": {"type": "sine", "value": 180e3, "amplitude": 80e3, "frequency_hz": 3.0}},
])
def test_every_branch_of_the_tick_gives_the_same_bits(sections):
    c = case(duration=1.0, **sections)
    _, a, _, b = _both(c)
    _assert_same(a, b)
    if "kp" in sections.get("controller", {}):
        assert np.abs(b["u_cmd"]).max() == c.valve.u_max  # it did saturate
    if "sensors" in sections:
        assert b["F_cell"].max() == 100.0 + c.cylinder.clevis_mass * c.sim.gravity  # clipped, then tared


def test_the_end_stop_flag_is_raised_alike():
    """A 41.2 mm stroke: the 20.18 mm load fits, the piston's 20.55 mm overshoot comes within
    0.1 mm of the end stop."""
    _, a, _, b = _both(case(duration=1.0, cylinder={"stroke": 0.0412}))
    _assert_same(a, b)
    assert b.hit_end_stop


@pytest.mark.parametrize("mu", ["instant", "hydraulic", "pneumatic"])
def test_bundles_give_the_same_bits_and_mu_pressures(mu):
    scene = load_scene(scene_path("bundle_msd.yaml"))
    c = with_overrides(scene.cases[0], bundle={"mu_pressure": mu}, sim={"duration": 1.0})
    _, a, _, b = _both(c)
    _assert_same(a, b)
    np.testing.assert_array_equal(a.mu_pressure, b.mu_pressure)
    assert a.energy == b.energy
    assert b.mu_pressure.shape == (1001, 3) and b.mu_pressure[-1].min() > 100e3


def test_a_run_leaves_the_simulation_where_the_python_loop_leaves_it():
    """Snapshots after the run agree, so stepping on from there (the viewer) agrees too."""
    c = case(ctrl="pi_ff", duration=0.5, sensors=NOISY)
    py, _, cc, _ = _both(c)
    s, t = py.snapshot(), cc.snapshot()
    for f in dataclasses.fields(s):
        np.testing.assert_array_equal(getattr(s, f.name), getattr(t, f.name), err_msg=f.name)
    assert (py._u, py._f_meas) == (cc._u, cc._f_meas)
    assert py.sample() == cc.sample()


def _error(sim):
    with pytest.raises(DivergenceError) as err:
        sim.run()
    return str(err.value)


def test_a_runaway_emulation_fails_with_the_same_error():
    c = case(m=0.5, zeta=0.1, duration=1.0)
    py, cc = _error(Simulation(c, compiled=False)), _error(Simulation(c))
    assert py == cc and "beyond the +-76.2 mm stroke" in cc


def test_a_numerical_divergence_fails_with_the_same_error_at_the_same_tick():
    """The reduced-order cylinder's velocity constraint stepped at 10x its stability limit (the
    model's step changed behind the up-front check) explodes within a few ticks; both loops
    stop at the same tick with the same message."""
    out = []
    for flag in (False, True):
        sim = Simulation(case(duration=1.0, cylinder={"model": "reduced"}), compiled=flag)
        sim.rig_model.opt.timestep = 10.0 * sim.cylinder.stable_step(sim.cyl, sim.case.cylinder.moving_mass)
        out.append((_error(sim), sim.tick))
    assert out[0] == out[1]
    assert out[1][0].startswith("case 't': the simulation diverged at t = ") and 0 < out[1][1] < 10


def _scene_case(scene, name, duration, **sections):
    c = next(c for c in load_scene(scene_path(scene)).cases if c.name == name)
    return with_overrides(c, sim={"duration": duration}, **sections)


@pytest.mark.parametrize("scene, name, sensors", [
    ("arm_1dof.yaml", "step_pi_ff", NOISY), ("arm_1dof.yaml", "sine_pi", {}),
    ("knee_seated.yaml", "sine_pi_ff", {}), ("arm_2dof.yaml", "sine_pi_ff", NOISY),
])
def test_limbs_give_the_same_bits_joint_positions_and_end_state(scene, name, sensors):
    """The emulated limb stepped in the compiled loop: rows, both limbs' joint positions and the
    limb's own MuJoCo state agree bit for bit, and the viewer steps on alike from there."""
    py, a, cc, b = _both(_scene_case(scene, name, 0.5, sensors=sensors))
    _assert_same(a, b)
    np.testing.assert_array_equal(a.limb_qpos, b.limb_qpos)
    assert np.ptp(b.limb_qpos) > 0.05  # the limb moved (rad)
    s, t = py.snapshot(), cc.snapshot()
    np.testing.assert_array_equal(s.load[0], t.load[0])  # the limb's integration state
    assert s.load[1:] == t.load[1:] and s.controller == t.controller and s.filter == t.filter
    assert py.sample() == cc.sample()
    assert py.step() == cc.step()


@pytest.mark.parametrize("name, sections", [
    # a 200 kPa supply: one MU cannot hold the steps, a second is recruited and released again
    ("orderly_steps", {"bundle": {"supply_pressure": 200e3}, "task": {"frequency_hz": 2.0}}),
    ("all_sine", {}),
])
def test_tasks_and_recruitment_give_the_same_bits(name, sections):
    py, a, cc, b = _both(_scene_case("recruitment_arm.yaml", name, 1.0, **sections))
    _assert_same(a, b)
    for field in ("limb_qpos", "mu_pressure", "active_mus"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    np.testing.assert_equal(a.energy, b.energy)  # an idle MU's efficiency is NaN
    active = b.active_mus
    if name.startswith("orderly"):
        assert active[0] == 1 and active.max() == 2 and np.count_nonzero(np.diff(active)) == 2
    else:
        assert (active == 3).all()
    s, t = py.snapshot(), cc.snapshot()
    assert s.task[:2] == t.task[:2] and s.task[4] == t.task[4]  # the integrals, the twin's last x_des
    assert (s.task[2].active, s.task[3].active) == (t.task[2].active, t.task[3].active)
    assert py.step() == cc.step()


@pytest.mark.parametrize("short_row", [True, False])
def test_the_limb_reads_its_path_as_a_whole_forward_pass_does(short_row):
    """MjcfLoad reads x and v by kinematics, com, tendon and J qvel (a long Jacobian row: by
    mj_fwdVelocity): the bits of mj_forward's."""
    for scene in ("arm_1dof.yaml", "arm_2dof.yaml"):
        sim = Simulation(_scene_case(scene, "sine_pi", 0.2), compiled=False)
        load, rng = sim.load, np.random.default_rng(3)
        load.short_row = short_row
        for _ in range(300):
            x, v, _ = load.step(rng.uniform(0.0, 400.0))
            mujoco.mj_forward(load.model, load.data)
            assert (x, v) == (load.l0 - load.data.ten_length[load.t], -load.data.ten_velocity[load.t])
        assert load.data.qvel.any()


def test_a_long_jacobian_row_reads_alike_on_both_loops():
    """The mj_fwdVelocity branch of a limb whose path spans four or more joints (none shipped:
    the two-joint arm is sent down it)."""
    c = _scene_case("arm_2dof.yaml", "sine_pi_ff", 0.3)
    py, cc = Simulation(c, compiled=False), Simulation(c)
    py.load.short_row = cc.load.short_row = False
    _assert_same(py.run(), cc.run())


def test_plug_ins_keep_the_python_loop():
    limb = load_scene(scene_path("recruitment_arm.yaml")).cases[0]
    assert compiled.supports(case()) and compiled.supports(limb)
    for c in (dataclasses.replace(limb, bundle=dataclasses.replace(limb.bundle, recruitment="r.py:R")),
              dataclasses.replace(limb, load=dataclasses.replace(limb.load, type="l.py:L"), task=case().task),
              dataclasses.replace(limb, controller=dataclasses.replace(limb.controller, type="external"))):
        assert not compiled.supports(c)


def test_a_diverging_limb_fails_with_the_same_error_at_the_same_tick():
    """The emulated limb's force actuator at a gain of 1e9 (changed behind the model checks): its
    first tick's MuJoCo warning stops both loops there, with MuJoCo's message."""
    out = []
    for flag in (False, True):
        sim = Simulation(_scene_case("arm_1dof.yaml", "step_pi_ff", 0.5), compiled=flag)
        sim.load.model.actuator_gainprm[sim.load.a, 0] = 1e9
        out.append((_error(sim), sim.tick))
    assert out[0] == out[1]
    assert out[1][1] == 1 and "(MuJoCo: Nan, Inf or huge value in QACC" in out[1][0]


def test_a_task_on_one_fam_gives_the_same_bits_and_its_pressure():
    """No bundle: the task's one FAM is the one MU whose commanded pressure is recorded."""
    c = _scene_case("arm_1dof.yaml", "step_pi_ff", 0.5,
                    task={"type": "sine", "joint": "elbow", "offset_deg": 10.0, "amplitude_deg": 8.0})
    _, a, _, b = _both(c)
    _assert_same(a, b)
    np.testing.assert_array_equal(a.mu_pressure, b.mu_pressure)
    assert b.mu_pressure.shape == (501, 1) and b.mu_pressure.max() > 100e3 and (b.active_mus == 1).all()
