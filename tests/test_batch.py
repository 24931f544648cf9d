"""Batches of runs on threads (famsim.sim.batch): the records and errors of single runs, whatever
the thread count, with simulations and desired twins shared between runs."""

import numpy as np
import pytest

from conftest import case
from famsim.config.paths import scene_path
from famsim.config.scene import load_scene, with_overrides
from famsim.errors import DivergenceError
from famsim.sim import batch, compiled
from famsim.sim.simulation import Simulation


def _single(c):
    try:
        return Simulation(c).run()
    except DivergenceError as exc:
        return exc


def _same(a, b):
    if isinstance(a, DivergenceError):
        assert isinstance(b, DivergenceError) and str(a) == str(b)
    else:
        np.testing.assert_array_equal(a.data, b.data)
        assert a.hit_end_stop == b.hit_end_stop


CASES = [
    # one structure and one twin for the first four (kp, ki, type change on a kept simulation)
    case(controller={"kp": 4000.0}), case(controller={"kp": 9000.0, "ki": 10000.0}),
    case(ctrl="pi_ff", controller={"kp": 5000.0}), case(controller={"kp": 30000.0}),  # saturates
    # another rig, the same twin; then another twin; a noisy load cell; the fast cylinder
    case(cylinder={"model": "reduced"}, sim={"timestep": 1e-4}), case(m=7.0, k=175.0, zeta=2.0),
    case(sensors={"load_cell_noise": 0.5, "filter_hz": 60.0, "seed": 3}),
    case(cylinder={"model": "fast"}, sim={"timestep": 1e-3}),
    case(m=0.5, zeta=0.1),  # the emulated load runs off: an error, as a result
    case(m=0.5, zeta=0.1, controller={"kp": 4000.0}),
]


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_a_batch_gives_the_records_and_errors_of_single_runs(threads):
    single = [_single(c) for c in CASES]
    assert sum(isinstance(r, DivergenceError) for r in single) == 2
    for a, b in zip(single, batch.run_many(CASES, threads), strict=True):
        _same(a, b)


def test_a_shared_twin_gives_the_record_of_the_run_that_steps_it():
    c = case(ctrl="pi_ff", duration=0.5)
    sim = Simulation(c)
    desired = sim.desired()
    assert desired.stop == -1 and np.isfinite(desired.x_des).all()
    alone = sim.run()
    np.testing.assert_array_equal(alone["x_des"], desired.x_des)
    other = Simulation(case(ctrl="pi", duration=0.5, controller={"kp": 3000.0}))  # another rig and gains
    _same(other.run(), other.run(desired))


def test_a_python_loop_case_takes_no_shared_twin():
    sim = Simulation(case(duration=0.1), compiled=False)
    with pytest.raises(ValueError, match="only a compiled run"):
        sim.desired()


def test_a_batch_runs_a_case_the_compiled_loop_cannot_take(tmp_path):
    """A limb or plug-in case is no batch case but runs there too, in the Python loop."""
    from pathlib import Path

    lead = f"{Path(__file__).parents[1] / 'examples/plugins/lead_pi.py'}:LeadPI"
    c = case(duration=0.2, controller={"type": lead})
    assert not batch.supports(c) and batch.supports(case())
    _same(_single(c), batch.run_many([c, case(duration=0.2)], 2)[0])


def test_limb_and_task_cases_run_on_threads_and_step_their_own_twin():
    """A limb case and a recruitment task take the compiled loop in a batch, stepping their twin
    in their own run (no shared twin), and give the single runs' records."""
    limb = with_overrides(load_scene(scene_path("arm_1dof.yaml")).cases[0], sim={"duration": 0.2})
    task = with_overrides(load_scene(scene_path("recruitment_arm.yaml")).cases[1], sim={"duration": 0.2})
    assert batch.supports(limb) and batch.supports(task)
    assert not compiled.shares_twin(limb) and not compiled.shares_twin(task) and compiled.shares_twin(case())
    with pytest.raises(ValueError, match="only a compiled run of a mass-spring-damper"):
        Simulation(limb).desired()
    out = batch.run_many([limb, task, case(duration=0.2)], 2)
    for c, rec in zip((limb, task), out[:2], strict=True):
        alone = _single(c)
        _same(alone, rec)
        np.testing.assert_array_equal(alone.limb_qpos, rec.limb_qpos)
