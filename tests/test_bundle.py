"""FAM bundles: geometry, MU pressure dynamics, force sums, and the single-FAM limit."""

import math

import mujoco
import numpy as np
import pytest

from conftest import case
from famsim import bundle, callbacks, fam
from famsim.rig import RigIndex, build_direct, build_rig, fam_vector, mu_of_fams
from famsim.sim import Simulation

P = 206840.0
THETA0 = math.radians(28.7)


def test_fam_volume_at_rest_and_its_rate():
    assert bundle.fam_volume(0.0, 0.127, 0.00635, THETA0) == pytest.approx(math.pi * 0.00635**2 * 0.127)
    for eps in (0.0, 0.05, 0.12):
        h = 1e-7
        numeric = (bundle.fam_volume(eps + h, 0.127, 0.00635, THETA0)
                   - bundle.fam_volume(eps - h, 0.127, 0.00635, THETA0)) / (2 * h)
        assert bundle.fam_volume_rate(eps, 1.0, 0.127, 0.00635, THETA0) == pytest.approx(numeric, rel=1e-6)
    # Contracting swells the bladder: the volume grows until theta reaches 54.7 deg.
    assert bundle.fam_volume(0.1, 0.127, 0.00635, THETA0) > bundle.fam_volume(0.0, 0.127, 0.00635, THETA0)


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
    from famsim.scene import SceneError

    with pytest.raises(SceneError, match=r"stability limit of the MU valves' pressure loop"):
        Simulation(case(bundle={"mu_fams": [1], "mu_pressure": "hydraulic", "pressure_band": 1e3}))
