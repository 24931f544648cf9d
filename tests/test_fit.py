"""famsim fit and compare: replay, recovery of known parameters, what the data cannot identify."""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest

from famsim.apps.cli import main
from famsim.config.paths import scene_path
from famsim.config.scene import load_scene, with_overrides
from famsim.fit import replay as rp, solve
from famsim.fit.keys import parse_keys
from famsim.measurements import Measured
from famsim.metrics.response import response_metrics
from famsim.physics.fam import F_FIT_COEFFS
from famsim.records import write_csv
from famsim.sim import compiled
from famsim.sim.control import CommandDelay
from famsim.sim.simulation import Simulation

SCENE = scene_path("rig_id.yaml")
NOISE = {"x_act": 5e-6, "P_A": 3e3, "P_B": 3e3}  # LVDT, chamber transducers; the load cell's is the scene's
OUTPUTS = ("x_act", "F_cell", "P_A", "P_B")


def _base(duration: float = 1.5):
    return with_overrides(load_scene(SCENE).cases[0], sim={"duration": duration})


def _recording(case, pressure: dict, seed: int) -> Measured:
    """A run of ``case`` as the rig records it: with the load cell's noise in the loop, and the
    LVDT's and the transducers' on what is written down."""
    rig = with_overrides(case, pressure=pressure, sensors={"load_cell_noise": 0.5, "seed": seed})
    sim = rp.simulate(rig)
    rng = np.random.default_rng(seed)
    sig = {s: sim[s] + rng.normal(0.0, NOISE.get(s, 0.0), len(sim["t"])) for s in OUTPUTS}
    sig.update(u_cmd=sim["u_cmd"], P_fam=sim["P_fam"])
    return Measured(f"synthetic seed {seed}", sim["t"], sig, "replay", OUTPUTS)


def test_command_delay_is_a_shift_with_a_blend():
    d = CommandDelay(2.5e-3, 1e-3)
    out = [d(float(u)) for u in range(1, 8)]
    # 2.5 ticks: half of u[k-2] and half of u[k-3]; zeros before the run
    assert out == [0.0, 0.0, 0.5, 1.5, 2.5, 3.5, 4.5]


def test_replay_reproduces_a_run_and_delay_keeps_the_python_loop(tmp_path):
    case = _base(1.0)
    run = rp.simulate(case)
    meas = Measured("run", run["t"], {s: run[s] for s in ("u_cmd", "P_fam", "x_act", "F_cell")}, "replay",
                    ("x_act", "F_cell"))
    tg = rp.Target.of(case, meas, tmp_path, "r")
    again = rp.simulate(tg.case)
    # the open loop of the recorded command gives back the closed loop's piston (the pressure
    # profile rounds P to 10 digits)
    assert np.max(np.abs(again["x_act"] - run["x_act"])) < 1e-9 * np.ptp(run["x_act"]) + 1e-12
    delayed = with_overrides(case, controller={"delay_s": 2e-3})
    assert not compiled.supports(delayed) and not compiled.supports(tg.case) and compiled.supports(case)
    rec = Simulation(with_overrides(tg.case, controller={"delay_s": 2e-3})).run()
    assert np.array_equal(rec["u_cmd"][2:-1], again["u_cmd"][:-3])


@pytest.fixture(scope="module")
def recovery(tmp_path_factory):
    """A rig whose valve flows 18 % more, whose oil column is 0.4x as stiff, whose seals rub 30 %
    harder and whose FAM pulls 8 % more per Pa (eq. 15's slope) than the scene says, fitted from
    the scene's values; a held-out excitation predicted."""
    base = _base()
    keys = parse_keys(["valve.c_v,cylinder.bulk_modulus,friction.coulomb,fam.f_fit[0]"], base)
    start = np.array([k.value(base) for k in keys])
    factors = np.array([1.18, 0.4, 1.3, 1.08])
    truth = rp.with_values(base, keys, start * factors)
    fit_rec = _recording(truth, {"type": "multisine", "seed": 0}, seed=1)
    held = _recording(truth, {"type": "steps", "f1_hz": 1.0, "f2_hz": 6.0, "amplitude": 50000.0, "seed": 3}, seed=2)
    folder = tmp_path_factory.mktemp("fit")
    tg = rp.Target.of(base, fit_rec, folder, "fit")
    tg_held = rp.Target.of(base, held, folder, "held")
    with rp.Rollouts([tg], keys, workers=1) as ev:
        res = solve.least_squares(ev, [k.name for k in keys], start, [k.lo for k in keys], [k.hi for k in keys])
    return res, start * factors, tg_held, keys


def test_synthetic_recovery_within_3_percent_and_covered(recovery):
    res, truth, _, _ = recovery
    assert res.converged and not res.unidentified
    err = res.value / truth - 1.0
    assert np.all(np.abs(err) < 0.03), dict(zip(res.names, err, strict=True))
    lo, hi = res.ci95.T
    assert np.all((lo <= truth) & (truth <= hi)), (lo, res.value, hi, truth)
    assert 0.7 < res.s < 1.5  # the residuals are down to the sensors' noise


def test_held_out_excitation_predicted_within_1_percent(recovery):
    res, _, tg, keys = recovery
    (start,), (fitted,) = rp.predictions([tg], keys, res.start), rp.predictions([tg], keys, res.value)
    before = {s: rp.nrmse(start[s], y) for s, y in tg.measured.items()}
    after = {s: rp.nrmse(fitted[s], y) for s, y in tg.measured.items()}
    assert all(v < 0.01 for v in after.values()), after
    assert all(before[s] > 3 * after[s] for s in after), (before, after)


def test_a_key_the_data_cannot_see_is_reported_unidentified(tmp_path):
    """The chamber relief valve never opens in these runs: its setting cannot be read from them."""
    base = _base(1.0)
    rec = _recording(with_overrides(base, valve={"c_v": 6.2e-8}), {"type": "multisine", "seed": 0}, seed=4)
    keys = parse_keys(["valve.c_v,cylinder.relief_pressure"], base)
    with rp.Rollouts([rp.Target.of(base, rec, tmp_path, "r")], keys, workers=1) as ev:
        res = solve.least_squares(ev, [k.name for k in keys], np.array([k.value(base) for k in keys]),
                                  [k.lo for k in keys], [k.hi for k in keys])
    assert "cylinder.relief_pressure" in res.unidentified and "valve.c_v" not in res.unidentified
    assert not math.isfinite(res.sigma[1]) or 1.96 * res.sigma[1] > 0.1 * res.value[1]
    assert res.value[0] == pytest.approx(6.2e-8, rel=0.01)


def test_an_estimate_of_zero_at_its_bound_is_reported_in_its_own_units():
    """A delay that the data push to its bound of 0 has no relative interval: the report gives
    the half-width in the key's units (it divided by zero)."""
    def ev(points):  # p0 -> 1.00005; p1 wants -1e-3, held at its bound 0
        return [np.array([p[0] - 1.0, p[1] + 1e-3, p[0] - 1.0001, p[1] + 1.1e-3]) for p in points]

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = solve.least_squares(ev, ["a", "delay"], np.array([2.0, 0.5]), [0.1, 0.0], [10.0, 1.0])
    assert abs(res.value[0] - 1.00005) < 1e-6 and res.value[1] == 0.0
    why = res.unidentified["delay"]
    assert re.fullmatch(r"95 % interval \+-[0-9.e-]+; at a bound", why), why
    assert "a" not in res.unidentified


def test_cli_fit_writes_a_runnable_scene_and_a_failed_fit_exits_1(tmp_path, capsys):
    case = with_overrides(_base(1.0), valve={"c_v": 6.0e-8})
    write_csv(Simulation(case).run(), tmp_path / "rig.csv")  # famsim's own CSV: read with no spec
    out = tmp_path / "fit"
    rc = main(["fit", str(SCENE), "--data", str(tmp_path / "rig.csv"), "--fit", "valve.c_v",
               "--out", str(out), "--workers", "1"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "iter   1" in text  # the progress display
    fitted = load_scene(out / "fitted.yaml")
    assert fitted.cases[0].valve.c_v == pytest.approx(6.0e-8, rel=1e-4)
    assert {p.name for p in out.iterdir()} >= {"fitted.yaml", "fit.json", "report.md", "fit_1_rig.png"}
    out2 = tmp_path / "fit2"
    rc = main(["fit", str(SCENE), "--data", str(tmp_path / "rig.csv"), "--fit", "valve.c_v,friction.viscous",
               "--out", str(out2), "--workers", "1", "--max-iter", "1"])
    captured = capsys.readouterr()
    assert rc == 1 and "did not converge" in captured.err
    doc = json.loads((out2 / "fit.json").read_text())
    assert doc["converged"] is False and "did not converge" in (out2 / "report.md").read_text()


def test_cli_compare_scores_a_replay_of_the_scene_itself(tmp_path, capsys):
    write_csv(Simulation(_base(1.0)).run(), tmp_path / "rig.csv")
    out = tmp_path / "cmp"
    assert main(["compare", str(SCENE), "--data", str(tmp_path / "rig.csv"), "--out", str(out)]) == 0
    doc = json.loads((out / "compare.json").read_text())
    sigs = doc["1_rig"]["signals"]
    assert set(sigs) == {"x_act", "F_cell", "P_A", "P_B"} and all(s["nrmse"] < 1e-6 for s in sigs.values())
    assert abs(sigs["x_act"]["delay_ms"]) < 0.01 and (out / "compare_1_rig.png").is_file()
    # the scene's multisine is no step: no step metrics, and the table says why
    assert sigs["x_act"]["step"] is None and "no step metrics: P_fam is not one step" in capsys.readouterr().out


def test_compare_gives_step_metrics_of_a_step_response_only(tmp_path, capsys):
    """A recording of a pressure step: the piston's step metrics, simulated and measured, from
    the step's start (a replay of the scene itself: they agree)."""
    step = with_overrides(_base(1.0), pressure={"type": "step", "value": 1.5e5, "t0": 0.2})
    write_csv(Simulation(step).run(), tmp_path / "rig.csv")
    out = tmp_path / "cmp"
    assert main(["compare", str(SCENE), "--data", str(tmp_path / "rig.csv"), "--out", str(out)]) == 0
    x = json.loads((out / "compare.json").read_text())["1_rig"]["signals"]["x_act"]
    st = x["step"]
    assert x["t_step"] == pytest.approx(0.2, abs=2e-3)
    assert st["x_ss"]["measured"] > 1e-3 and st["t_peak"]["measured"] > 0.2
    for k in ("x_ss", "t_peak", "overshoot_pct"):
        assert st[k]["simulated"] == pytest.approx(st[k]["measured"], rel=1e-6, abs=1e-9), k
    assert f"step at {x['t_step']:.3f} s, sim / meas: x_ss" in capsys.readouterr().out


def test_table3_by_the_fitted_loop():
    """The study's fit (examples/study_table3_fit.py -> scenes/studies/table3_fitted.yaml): the
    six damped frequencies of the paper's Table 3 within 5 % rms, each within 8 %, falling with m
    and with zeta as the paper's do; zeta = 25, which the paper found "difficult to obtain because
    it was so heavily damped", barely rings: it overshoots, by at most 5 %. Both fitted keys
    matter: the same FAM under a loop three times as fast does not ring at all (the loads are
    overdamped), and the Table 1 FAM's blocked-force fit (Meller's, the start) under the fitted
    loop is too soft (omega_d more than 10 % rms off)."""
    paper = {"m5_z20": 7.12, "m6_z20": 5.85, "m7_z20": 5.44, "m5_z15": 8.36, "m6_z15": 7.95, "m7_z15": 7.54}
    scene = load_scene(scene_path("studies/table3_fitted.yaml"))

    def responses(**change) -> dict:
        out = {}
        for case in scene.cases:
            sim = rp.simulate(with_overrides(case, **change) if change else case)
            out[case.name] = response_metrics(sim["t"], sim["x_act"], 1e-5)
        return out

    def errors(got: dict) -> np.ndarray:  # a case that does not ring: an error of 100 %
        return np.array([(got[n]["wd_rad_s"] or 0.0) / v - 1.0 for n, v in paper.items()])

    got = responses()
    err = errors(got)
    assert np.sqrt(np.mean(err**2)) < 0.05 and np.all(np.abs(err) < 0.08), err
    wd = {n: m["wd_rad_s"] or math.nan for n, m in got.items()}  # nan fails every comparison
    for m in (5, 6, 7):
        assert wd[f"m{m}_z15"] > wd[f"m{m}_z20"] > wd[f"m{m}_z25"], (m, wd)
        assert 0.0 < (got[f"m{m}_z25"]["overshoot_pct"] or 0.0) <= 5.0, got[f"m{m}_z25"]
    for z in (15, 20, 25):
        assert wd[f"m5_z{z}"] > wd[f"m6_z{z}"] > wd[f"m7_z{z}"], (z, wd)
    case = scene.cases[0]
    fast = responses(controller={"kp": 3.0 * case.controller.kp})
    assert all(m["wd_rad_s"] is None and not m["overshoot_pct"] for m in fast.values()), fast
    meller = responses(fam={"f_fit": (F_FIT_COEFFS[0], case.fam.f_fit[1])})
    assert np.sqrt(np.mean(errors(meller) ** 2)) > 0.10, errors(meller)