"""The fast cylinder model (cylinder.model: fast): the reduced-order cylinder with its stiff
damper as the piston joint's damping, one physics step per 1 ms control tick."""

import numpy as np
import pytest

from famsim.config.scene import with_overrides
from famsim.errors import SceneError
from famsim.model.checks import check_case
from famsim.model.parameters import cylinder_vector
from famsim.physics import hydraulics as hy
from famsim.sim.simulation import Simulation
from conftest import case

ONE_STEP = {"timestep": 1e-3}  # the 1 ms control period


@pytest.mark.parametrize("u, v", [(3.0, 0.02), (3.0, -0.05), (-4.0, 0.01), (0.0, 0.03), (10.0, 0.3)])
def test_the_fast_force_and_the_joint_damper_make_the_reduced_force(u, v):
    prm = cylinder_vector(case(cylinder={"model": "fast"}))
    assert prm[hy.KV] == 2e5  # fast_kv, not reduced_kv
    assert hy.fast_force(u, v, prm) - prm[hy.KV] * v == pytest.approx(hy.reduced_force(u, v, prm), abs=1e-9)


def test_the_damper_is_stepped_implicitly_and_the_load_cell_reads_that_acceleration():
    """Backward Euler in the damper: one step changes a sliding piston's velocity by
    M / (M + h B) of what explicit Euler would, B = viscous friction + fast_kv; the load cell
    reads what MuJoCo's force sensor gives at that acceleration."""
    import mujoco

    from famsim.physics import callbacks

    c = case(cylinder={"model": "fast"}, sim=ONE_STEP)
    sim = Simulation(c)
    m, d, sensor = sim.rig_model, sim.rig, sim.idx.force_sensor
    b = c.friction.viscous + c.cylinder.fast_kv
    assert m.dof_damping[0] == b
    ratio = c.cylinder.moving_mass / (c.cylinder.moving_mass + 1e-3 * b)
    d.qvel[0] = 0.05
    with callbacks.installed():
        mujoco.mj_forward(m, d)
        explicit = float(d.qacc[0])
        read = d.sensordata[sensor] + sim._cell_gain * explicit
        d.qacc[0] = explicit * ratio
        mujoco.mj_rnePostConstraint(m, d)
        mujoco.mj_sensorAcc(m, d)
        assert read == pytest.approx(d.sensordata[sensor], rel=1e-9, abs=1e-9)
        assert abs(read - d.sensordata[sensor]) < 1e-6 * abs(sim._cell_gain * explicit)  # not a no-op
        d.qacc[0] = explicit
        mujoco.mj_Euler(m, d)
    assert (d.qvel[0] - 0.05) / 1e-3 == pytest.approx(explicit * ratio, rel=1e-12)
    assert abs(explicit) * 1e-3 > 0.05  # explicit Euler would overshoot v = 0 (h B / M = 67)
    assert Simulation(case())._cell_gain == 0.0  # the full model reads MuJoCo's sensor as it is


def test_fast_is_stable_at_one_step_per_tick_where_the_reduced_model_is_refused():
    fast = case(cylinder={"model": "fast"}, sim=ONE_STEP)
    check_case(fast)
    assert fast.substeps == 1
    reduced = with_overrides(fast, cylinder={"model": "reduced", "reduced_kv": fast.cylinder.fast_kv})
    with pytest.raises(SceneError, match="stability limit of this cylinder model; allowed: < 3e-05 s"):
        check_case(reduced)
    rec = Simulation(with_overrides(fast, sim={"duration": 3.0})).run()  # h kv / m = 67
    x = rec["x_act"]
    assert np.isfinite(x).all() and np.isnan(rec["P_A"]).all()
    tail = x[-500:]
    assert tail.max() - tail.min() < 0.02 * x.max()  # settled


def test_fast_is_within_one_percent_nrmse_of_full_order_on_all_nine_table1_cases(table1):
    """x_act at one step per tick against the full-order model at its converged 2e-4 s, the
    NRMSE over the 3 s run normalized by the full-order peak (measured: <= 0.28 %)."""
    worst = 0.0
    for c in table1.cases:
        full = Simulation(c).run()["x_act"]
        fast = Simulation(with_overrides(c, cylinder={"model": "fast"}, sim=ONE_STEP)).run()["x_act"]
        nrmse = np.sqrt(np.mean((fast - full) ** 2)) / np.max(np.abs(full))
        assert nrmse < 0.01, c.name
        worst = max(worst, nrmse)
    assert worst > 1e-4  # a different model, not the same run


def test_an_unknown_cylinder_model_names_the_three():
    """fast takes every load, controller and MU variant the other models take: its only error
    path is the model's name (and fast_kv's range, checked like every number)."""
    from famsim.config.scene import parse_scene

    with pytest.raises(SceneError, match=r"^s.yaml: cases\[0\].cylinder.model: 'quick' is not allowed; "
                                         r"use one of 'full', 'reduced', 'fast'$"):
        parse_scene({"cases": [{"name": "a", "cylinder": {"model": "quick"}}]}, "s.yaml")
