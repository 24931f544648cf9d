"""FAM bundles: geometry, MU pressure dynamics, force sums, and the single-FAM limit."""

import math

import mujoco
import numpy as np
import pytest

from conftest import assert_replays_exactly, case
from famsim.physics import bundle, callbacks, fam
from famsim.model.rig import RigIndex
from famsim.model.build import build_direct, build_rig
from famsim.model.parameters import fam_vector
from famsim.model.actuators import mu_of_fams
from famsim.sim.simulation import Simulation

P = 206840.0
THETA0 = math.radians(28.7)


def test_fam_volume_at_rest_and_its_rate():
    prm = fam.fam_params(0.127, THETA0)
    assert fam.fluid_volume(0.0, prm) == pytest.approx(math.pi * 0.00635**2 * 0.127)
    for eps in (0.0, 0.05, 0.12):
        h = 1e-7
        numeric = (fam.fluid_volume(eps + h, prm) - fam.fluid_volume(eps - h, prm)) / (2 * h)
        assert fam.fluid_volume_rate(eps, 1.0, prm) == pytest.approx(numeric, rel=1e-6)
    # Contracting swells the bladder: the volume grows until theta reaches 54.7 deg.
    assert fam.fluid_volume(0.1, prm) > fam.fluid_volume(0.0, prm)


def test_rig_bundle_has_one_tendon_per_fam_grouped_in_mus():
    c = case(bundle={"mu_fams": [1, 2, 3]})
    m = build_rig(c)
    assert m.ntendon == 6 and len(RigIndex.of(m).fams) == 6
    assert mu_of_fams(c) == [0, 1, 1, 2, 2, 2]
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_tendon(m, d)
    np.testing.assert_allclose(d.ten_length, 0.127, atol=1e-9)  # all in parallel, all at L0


def test_bundle_force_is_the_sum_of_the_mu_forces():
    c = case(bundle={"mu_fams": [1, 2, 3]})
    m = build_rig(c)
    d = mujoco.MjData(m)
    idx = RigIndex.of(m)
    pressures = [150e3, 250e3, 350e3]
    for a, mu in zip(idx.fams, mu_of_fams(c), strict=True):
        d.ctrl[a] = pressures[mu]
    d.qpos[idx.qpos] = 0.004
    with callbacks.installed():
        mujoco.mj_forward(m, d)
    eps = 0.004 / 0.127
    prm = fam_vector(c)
    expected = sum(n * fam.fam_force(p, eps, prm) for n, p in zip((1, 2, 3), pressures, strict=True))
    assert -sum(d.actuator_force[a] for a in idx.fams) == pytest.approx(expected, rel=1e-9)
    # ... and the load cell, a MuJoCo force sensor, reads that sum (less the clevis's weight and
    # inertia: the piston is held, so only its weight).
    reading = idx.force_axis_sign * d.sensordata[idx.force_sensor]
    a_clevis = d.qacc[idx.qvel]
    assert reading == pytest.approx(expected - 0.05 * (9.81 + a_clevis), rel=1e-6)


def test_a_single_mu_bundle_is_exactly_the_core_model():
    core = Simulation(case(ctrl="pi_ff", duration=0.5)).run()
    single = Simulation(case(ctrl="pi_ff", duration=0.5, bundle={"mu_fams": [1]})).run()
    np.testing.assert_array_equal(single.data, core.data)


def test_three_instant_mus_of_two_pull_like_six_fams():
    """Six FAMs at one pressure pull six times one FAM: with the load scaled by six, the
    emulated and desired responses are the same as one FAM's on the original load."""
    one = Simulation(case(ctrl="pi_ff", duration=1.0, zeta=2.0)).run()
    six = Simulation(case(ctrl="pi_ff", duration=1.0, m=30.0, k=750.0, zeta=2.0,
                          bundle={"mu_fams": [2, 2, 2]})).run()
    np.testing.assert_allclose(six["x_des"], one["x_des"], atol=2e-6)
    assert np.max(np.abs(six["x_act"] - six["x_des"])) < 0.02 * np.max(six["x_des"])


def test_hydraulic_mu_pressure_rises_at_the_valve_flow_and_holds_its_command():
    c = case(duration=0.3, bundle={"mu_fams": [2], "mu_pressure": "hydraulic"})
    m = build_direct(c)
    d = mujoco.MjData(m)
    fams = RigIndex.of_fams(m)
    prm = m.actuator_user[fams[0], 1:]

    def pressure():
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        eps = (0.127 - d.ten_length[m.tendon("fam").id]) / 0.127
        return bundle.mu_pressure(d.act[m.actuator_actadr[fams[0]]], eps, prm)

    b, h = c.bundle, c.sim.timestep
    share_flow = b.valve_flow / 2  # valve fully open at the start: (P_cmd - 0) > the band
    volume = math.pi * 0.00635**2 * 0.127 + b.dead_volume / 2
    with callbacks.installed():
        for a in fams:
            d.ctrl[a] = P
        mujoco.mj_step(m, d)
        # First step by hand: P' = E / V Q, Q = the share of the valve's rated flow.
        assert pressure() == pytest.approx(b.bulk_modulus / volume * share_flow * h, rel=1e-3)
        mujoco.mj_step(m, d, 1500)  # 0.3 s
    assert pressure() == pytest.approx(P, rel=0.01)  # then the MU holds its command
    assert d.act[m.actuator_actadr[fams[1]]] == d.act[m.actuator_actadr[fams[0]]]  # one MU, one pressure


def test_an_unstable_mu_valve_loop_is_refused_up_front():
    from famsim.errors import SceneError

    with pytest.raises(SceneError, match=r"stability limit of the MU valves' pressure loop"):
        Simulation(case(bundle={"mu_fams": [1], "mu_pressure": "hydraulic", "pressure_band": 1e3}))


def _task_case(recruitment, duration=2.0, **task):
    from famsim.config.paths import data_root

    return case(ctrl="pi_ff", duration=duration,
                load={"type": "mjcf", "file": str(data_root() / "mjcf" / "loads" / "arm_1dof.xml"),
                      "origin": "fam_origin", "insertion": "fam_insertion"},
                bundle={"mu_fams": [2, 2, 2], "mu_pressure": "hydraulic", "recruitment": recruitment},
                task={"type": "sine", "joint": "elbow", "offset_deg": 10.0, "amplitude_deg": 8.0, **task})


def test_energy_balances_within_1_percent():
    """Supplied = throttled + exhausted + stored + fluid work on the FAMs (= mechanical work +
    the kappa-model's mismatch), each integrated by MuJoCo beside the MU pressures."""
    rec = Simulation(_task_case("orderly")).run()
    for e in (*rec.energy["mus"], rec.energy["bundle"]):
        if e["supplied"] > 1e-6:
            assert abs(e["residual"]) < 0.01 * e["supplied"]
    b = rec.energy["bundle"]
    assert b["supplied"] > b["throttling"] > 0 and 0 < b["mech_work_positive"] < b["fluid_work"] + b["exhaust"]
    assert b["mismatch"] == pytest.approx(b["fluid_work"] - b["mech_work"])


def test_orderly_recruitment_saves_energy_at_low_load():
    """A light task needs one MU near supply pressure instead of three throttled ones."""
    every = Simulation(_task_case("all")).run()
    orderly = Simulation(_task_case("orderly")).run()
    assert np.all(every.active_mus == 3)
    assert np.mean(orderly.active_mus) < 1.5
    assert orderly.energy["bundle"]["efficiency"] > 2 * every.energy["bundle"]["efficiency"]
    assert orderly.energy["bundle"]["supplied"] < 0.6 * every.energy["bundle"]["supplied"]


@pytest.mark.parametrize("model", ["kappa", "ideal", "thick_wall"])
def test_the_pressure_for_a_demand_meets_it_and_is_capped(model):
    """False position finds the pressure at which n FAMs pull the demand (to the force of
    PRESSURE_TOL x p_max), for every FAM model, from the strain at rest to 25 %; nothing below a
    positive demand, p_max above what p_max can give."""
    from famsim.sim.recruitment import PRESSURE_TOL, pressure_for

    fam_cfg = {"model": model} if model != "thick_wall" else {"model": model, "r0": 0.0127, "r_inner": 0.0064,
                                                                   "bladder_modulus": 2e5}
    prm = fam_vector(case(fam=fam_cfg))
    p_max = 620e3
    for n in (1, 3):
        for eps in (0.0, 0.05, 0.15, 0.25):
            top = n * fam.fam_force(p_max, eps, prm)
            for share in (0.01, 0.3, 0.9):
                p = pressure_for(share * top, n, eps, prm, p_max)
                slope = n * (fam.fam_force(p + 1.0, eps, prm) - fam.fam_force(p - 1.0, eps, prm)) / 2.0
                assert 0.0 < p < p_max
                assert abs(n * fam.fam_force(p, eps, prm) - share * top) <= 2 * slope * PRESSURE_TOL * p_max
            assert pressure_for(1.01 * top, n, eps, prm, p_max) == p_max
            assert pressure_for(0.0, n, eps, prm, p_max) == pressure_for(-5.0, n, eps, prm, p_max) == 0.0


def test_orderly_recruits_the_next_mu_when_the_active_ones_saturate():
    from famsim.sim.recruitment import Orderly, pressure_for

    prm = fam_vector(case())
    rec = Orderly([1, 2, 3], prm, 700e3)
    one_mu_max = fam.fam_force(700e3, 0.02, prm)
    assert rec.commands(0.5 * one_mu_max, 0.02)[1:] == [0.0, 0.0] and rec.active == 1
    cmds = rec.commands(2.0 * one_mu_max, 0.02)  # beyond one MU: two (1 + 2 FAMs) share it
    assert rec.active == 2 and cmds[2] == 0.0
    assert cmds[0] == cmds[1] == pytest.approx(pressure_for(2.0 * one_mu_max, 3, 0.02, prm, 700e3))
    rec.commands(0.8 * one_mu_max, 0.02)  # hysteresis: one MU would need > 0.7 P_S, stay at two
    assert rec.active == 2
    rec.commands(0.3 * one_mu_max, 0.02)
    assert rec.active == 1


class HalfAndHalf:
    """A user's recruitment controller (here it simply delegates to the built-in one)."""

    def __init__(self, mu_fams, prm, supply):
        from famsim.sim.recruitment import AllTogether

        self.inner, self.active = AllTogether(mu_fams, prm, supply), len(mu_fams)

    def commands(self, force, eps):
        return self.inner.commands(force, eps)


def test_a_user_recruitment_class_plugs_in():
    rec = Simulation(_task_case("test_bundle:HalfAndHalf", duration=0.5)).run()
    assert np.all(rec.active_mus == 3)
    ref = Simulation(_task_case("all", duration=0.5)).run()
    np.testing.assert_array_equal(rec.data, ref.data)


def test_pneumatic_mu_lags_its_command_rate_limited_then_first_order():
    c = case(duration=0.5, bundle={"mu_fams": [2], "mu_pressure": "pneumatic_lag", "tau": 0.03, "max_rate": 5e6})
    sim = Simulation(c)
    rec = sim.run()
    p = rec.mu_pressure[:, 0]
    assert p[10] == pytest.approx(min(5e6 * 0.010, P), rel=0.02)  # valve-limited ramp: 5 MPa/s
    k = np.argmax(p > 0.9 * P)
    assert 0.03 < rec["t"][k] < 0.12  # then the 30 ms lag
    assert p[-1] == pytest.approx(P, rel=1e-3)
    assert rec.energy is None  # a lag has no energy accounting


def test_snapshot_restore_is_exact_with_recruitment():
    assert_replays_exactly(Simulation(_task_case("orderly", duration=0.6)))
