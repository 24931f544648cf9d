"""Frequency responses of the emulation (famsim frf): excitations, estimates, the linear loop
model, the transparency band, the Z-width, and the command line's error paths."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest
import yaml

from conftest import case
from famsim.apps.cli import main
from famsim.apps.frf import DEFAULT_AMPLITUDE, FrfOptions, excited_case, run_case
from famsim.apps.zwidth import probe_all, with_damping
from famsim.config.scene import PressureConfig, parse_scene, with_overrides
from famsim.errors import SceneError
from famsim.metrics import frf as est
from famsim.metrics.loop import (coupled_stable, desired_admittance, desired_excursion, emulated_admittance,
                                 operating_point, passive, passive_up_to, smallest_damping)
from famsim.model.parameters import fam_vector
from famsim.physics import fam
from famsim.sim import compiled
from famsim.sim.inputs import excitation, force_at, pressure_at

# The shortest record the estimate allows: 1 s lead-in, then 1 Hz lines over 3 periods (one
# settles, two are averaged); 40 Hz is above every transparency band here.
SHORT = FrfOptions(band=(1.0, 40.0), duration=4.0)


@pytest.fixture(scope="module")
def table1_frf(table1):
    """Every Table 1 load under pi and pi_ff, excited by the default multisine."""
    out = {}
    for ctrl in ("pi", "pi_ff"):
        for c in table1.cases:
            excited, where = excited_case(with_overrides(c, controller={"type": ctrl}), SHORT, "t", c.name)
            out[ctrl, c.name] = run_case(excited, where)
    return out


# ----------------------------------------------------------------------------- excitations


@pytest.mark.parametrize("kind", ["chirp", "multisine", "steps"])
def test_excitations_are_periodic_with_the_set_peak_and_content_on_every_line(kind):
    cfg = PressureConfig(type=kind, value=2e5, amplitude=1e4, f1_hz=0.5, f2_hz=50.0, lead_in=1.0)
    t = np.arange(0, 7000) * 1e-3  # 1 kHz: the lead-in, then three periods of 2 s
    p = np.array([pressure_at(cfg, tk) for tk in t])
    assert p[0] == 0.0 and p[500] == pytest.approx(1e5)  # raised cosine: half way at half time
    one, two, three = p[1000:3000], p[3000:5000], p[5000:7000]
    np.testing.assert_allclose(one, two, atol=1e-6)
    np.testing.assert_allclose(one, three, atol=1e-6)
    dev = one - cfg.value
    assert 0.99e4 <= np.max(np.abs(dev)) <= 1.01e4  # the peak is the amplitude
    spectrum = np.abs(np.fft.rfft(dev))[1:101]  # lines 0.5 .. 50 Hz
    assert spectrum.min() > 0.03 * spectrum.max()
    if kind != "chirp":  # equal power on every line (a log sweep dwells longer low)
        assert spectrum.min() > 0.5 * spectrum.max()


def test_an_excitation_needs_a_band_below_nyquist_and_an_amplitude_that_keeps_the_fam_pressurized():
    base = {"name": "a", "pressure": {"type": "multisine", "value": 2e5, "amplitude": 1e4}}
    for change, message in (({"f2_hz": 600.0}, ("cases[0].pressure.f2_hz: 600 Hz is not below the Nyquist "
                                                 "frequency 500 Hz of the 1000 Hz control rate")),
                            ({"f1_hz": 5.0, "f2_hz": 4.0}, "cases[0].pressure.f2_hz: 4 Hz must exceed f1_hz (5 Hz)"),
                            ({"amplitude": 0.0}, "cases[0].pressure.amplitude: 0 Pa is out of range; allowed: > 0"),
                            ({"amplitude": 3e5}, "allowed: > 0 and < value (200000 Pa)")):
        data = {"cases": [{**base, "pressure": {**base["pressure"], **change}}]}
        with pytest.raises(SceneError, match=re.escape(message)):
            parse_scene(data, "s.yaml")


# ----------------------------------------------------------------------------- estimates


def test_felt_force_blends_the_held_pressure_steps_as_the_integrator_applies_them():
    c = case()
    prm, x = fam_vector(c), np.array([0.01, 0.01, 0.011])
    p = np.array([2e5, 2e5, 2.1e5])
    felt = est.felt_force(c, p, x)
    f = lambda pk, xk: fam.fam_force(pk, xk / c.fam.L0, prm)  # noqa: E731
    assert felt[1] == pytest.approx(f(2e5, 0.01))  # no step: the force itself
    w = 0.5 * (1 + 2e-4 / 1e-3)  # h = 2e-4 s, T = 1 ms: 0.6 of the new pressure
    assert felt[2] == pytest.approx(0.6 * f(2.1e5, 0.011) + 0.4 * f(2e5, 0.011)) and w == 0.6


def test_transparency_band_is_interpolated_to_the_first_crossing_and_skips_incoherent_lines():
    f = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    deg = np.array([-2.0, -4.0, -8.0, -12.0, -20.0])  # crosses -10 deg half way from 3 to 4 Hz
    db = np.array([0.1, 0.2, 0.3, 0.9, 3.0])
    ratio = 10 ** (db / 20) * np.exp(1j * np.radians(deg))
    assert est.transparency_band(f, ratio) == (pytest.approx(3.5), "phase")
    db[2] = 2.0  # now magnitude fails first, at 3 Hz: 0.2 dB at 2 Hz, 2 dB at 3 Hz -> 1 dB at 2.444 Hz
    ratio = 10 ** (db / 20) * np.exp(1j * np.radians(deg))
    assert est.transparency_band(f, ratio) == (pytest.approx(2.0 + 0.8 / 1.8), "magnitude")
    valid = np.array([True, True, False, True, True])  # the 3 Hz line does not count
    assert est.transparency_band(f, ratio, valid)[1] == "phase"
    assert est.transparency_band(f, np.ones(5, complex)) == (5.0, "band")
    top_unusable = np.array([True, True, True, True, False])
    assert est.transparency_band(f, np.ones(5, complex), top_unusable) == (4.0, "coherence")
    assert est.transparency_band(f, ratio * 10) == (None, "magnitude")  # out already at 1 Hz


def test_ideal_plant_the_twin_against_itself_matches_the_analytic_msd_admittance(table1_frf):
    for r in table1_frf.values():
        keep = r.desired.coherence > 0.99
        assert keep.sum() >= 35, r.case.name  # nearly every line from 1 to 40 Hz counts
        db, deg = est.db_deg(r.desired.h[keep] / desired_admittance(r.case, r.desired.f[keep]))
        assert np.max(np.abs(db)) < 0.2 and np.max(np.abs(deg)) < 2.0, r.case.name


def _stuck_at_low_frequency(r) -> bool:
    """The piston's stiction (friction that holds) can put the emulated admittance more than
    1 dB off at the lowest line under plain PI: then there is no band below which to compare."""
    return r.summary["transparency_hz"] is None and r.summary["transparency_limited_by"] == "magnitude"


def test_the_rig_agrees_with_the_linear_loop_model_within_1_db_below_its_transparency_band(table1_frf):
    stuck = [key for key, r in table1_frf.items() if _stuck_at_low_frequency(r)]
    assert len(stuck) <= 1 and all(ctrl == "pi" for ctrl, _ in stuck), stuck
    for (ctrl, name), r in table1_frf.items():
        if (ctrl, name) in stuck:
            continue
        f_t = r.summary["transparency_hz"]
        below = (r.desired.f <= f_t) & r.emulated.adequate
        assert below.sum() >= (4 if ctrl == "pi" else 20), name  # of the 6 (pi) or 24 lines below
        db, _ = est.db_deg(r.emulated.h[below] / r.emulated_lin[below])
        assert np.max(np.abs(db)) < 1.0, (ctrl, name)
        # and the model's own band is within 15 % of the estimate's (25 % with feed-forward: the
        # model has no seal friction, which the feed-forward does not compensate)
        tol = 0.15 if ctrl == "pi" else 0.25
        assert r.summary["transparency_hz_linear"] == pytest.approx(f_t, rel=tol), (ctrl, name)


def test_feed_forward_widens_the_transparency_band_on_every_table1_load(table1_frf, table1):
    for c in table1.cases:
        pi, ff = (table1_frf[ctrl, c.name].summary for ctrl in ("pi", "pi_ff"))
        if _stuck_at_low_frequency(table1_frf["pi", c.name]):  # no band at all under plain PI
            assert ff["transparency_hz"] > 10.0, c.name
            continue
        assert pi["transparency_limited_by"] == "phase"  # the position loop's lag ends it
        assert 5.0 < pi["transparency_hz"] < 10.0
        assert ff["transparency_hz"] > 2.5 * pi["transparency_hz"], c.name


# ----------------------------------------------------------------------------- linear model


def test_operating_point_is_the_static_equilibrium_of_table1():
    for m, k, x_ss in ((5.0, 125.0, 10.99e-3), (6.0, 150.0, 9.41e-3), (7.0, 175.0, 7.89e-3)):
        c = case(m=m, k=k)
        op = operating_point(c)
        assert op.lifts and op.x == pytest.approx(x_ss, abs=0.01e-3)  # README Table 1 x_ss des
        assert fam.fam_force(c.pressure.value, op.x / c.fam.L0, fam_vector(c)) == pytest.approx(m * 9.81 + k * op.x)
    assert not operating_point(case(m=14.0)).lifts  # above F_fit / g = 12.8 kg


def test_linear_model_holds_the_static_load_exactly_and_its_stability_limit_is_c_kf_t():
    for ctrl in ("pi", "pi_ff"):
        c = case(ctrl=ctrl)
        op = operating_point(c)
        # at low frequency the PI integral makes the piston follow the load: X/F = 1/k
        assert emulated_admittance(c, np.array([1e-4]), op)[0] == pytest.approx(1 / 125.0, rel=1e-3)
    c = case(ctrl="pi")
    op = operating_point(c)
    c_crit = smallest_damping(c, lambda cs: coupled_stable(cs, op))
    # docs/model.md §9: c_crit = k_F T, T the emulation's phase lag as a delay at the coupled mode
    at = with_damping(c, c_crit)
    w_c = math.sqrt((c.load.k + op.k_fam) / c.load.m)
    f_c = np.array([w_c / (2 * math.pi)])
    lag = -np.angle(emulated_admittance(at, f_c, op, held=False) / desired_admittance(at, f_c))[0] / w_c
    assert c_crit == pytest.approx(op.k_fam * lag, rel=0.15)
    assert 20.0 < c_crit < 30.0  # N s/m: the ~25 N s/m that pi's delay takes (README)
    # the same delay makes the rig active above a frequency: Re Z = c - (m w^2 - k) T = 0
    t_eff = c_crit / op.k_fam
    load = case(m=5.0, zeta=1.0).load  # c = 50 N s/m
    f_p = math.sqrt((load.c / t_eff + load.k) / load.m) / (2 * math.pi)
    assert passive_up_to(case(ctrl="pi"), op) == pytest.approx(f_p, rel=0.05)
    assert passive(case(ctrl="pi"), (0.5, 0.8 * f_p), op) and not passive(case(ctrl="pi"), (0.5, 1.2 * f_p), op)
    # pi_ff's lead keeps the rig passive up to its spool's lag, near 50 Hz, whatever the damping
    ff = case(ctrl="pi_ff")
    assert 45.0 < passive_up_to(with_damping(ff, 10.0)) < passive_up_to(with_damping(ff, 250.0)) < 60.0


# ----------------------------------------------------------------------------- Z-width


def test_zwidth_boundary_agrees_with_time_domain_runs_on_each_side():
    """Probes at 0.6 and 1.6 times the linear model's least stable damping: 12 on the unstable
    side, 10 on the stable one. The seal's stiction, which the linear model leaves out, keeps the
    lightest load (m = 2 kg) in a small stick-slip ring just above the boundary (decay 0.95-0.98
    at 1.6x and 2x, pi and pi_ff with a 20 Hz filter), which the probe cannot tell from a loop
    that does not decay: those two stable-side probes are left out."""
    points = [("pi", None, m, k) for m, k in ((2, 125), (5, 125), (5, 2000), (10, 500), (7, 175), (7, 500))]
    points += [("pi_ff", 20.0, m, k) for m, k in ((2, 125), (5, 125), (5, 2000), (10, 500), (10, 125))]
    points += [("pi", 40.0, 5, 125)]
    cases, expect = [], []
    for ctrl, filt, m, k in points:
        base = case(m=float(m), k=float(k), ctrl=ctrl, sensors={"filter_hz": filt})
        op = operating_point(base)
        c_crit = smallest_damping(base, lambda cs, op=op: coupled_stable(cs, op))
        assert 15.0 < c_crit < 100.0, (ctrl, filt, m, k)
        for factor, stable in ((0.6, False), (1.6, True)):
            if stable and m == 2:
                continue
            cases.append(with_damping(base, factor * c_crit))
            expect.append(((ctrl, filt, m, k, factor), stable))
    assert sum(stable for _, stable in expect) == 10 and sum(not stable for _, stable in expect) == 12
    got = probe_all(cases, workers=2)
    wrong = [(where, p) for (where, stable), p in zip(expect, got, strict=True) if p.stable != stable]
    assert not wrong, wrong


# ----------------------------------------------------------------------------- command line


SCENE = """
name: frf_short
defaults:
  pressure: {value: 206840.0}
cases:
  - {name: m5_z1, load: {m: 5.0, k: 125.0, zeta: 1.0}}
"""


def test_the_default_amplitude_is_as_large_as_is_safe():
    """famsim's default excitation (no --amplitude, no excitation in the scene) is DEFAULT_AMPLITUDE
    where its linearized motion stays within half way of the rope (Table 1's multisine), and scaled
    down to exactly half way where it would not (a 2-30 Hz chirp on m5_z1 concentrates it); an
    amplitude the user gives is never changed, only refused."""
    scene = parse_scene(yaml.safe_load(SCENE), "s.yaml")
    wide, _ = excited_case(scene.cases[0], FrfOptions(), "s.yaml", "cases[0]")
    assert wide.pressure.amplitude == DEFAULT_AMPLITUDE
    narrow, _ = excited_case(scene.cases[0], FrfOptions(band=(2.0, 30.0), excitation="chirp"), "s.yaml", "cases[0]")
    op = operating_point(narrow)
    lo, _ = desired_excursion(narrow, op)
    assert narrow.pressure.amplitude < 0.5 * DEFAULT_AMPLITUDE
    assert lo == pytest.approx(0.5 * op.x, rel=1e-9)
    with pytest.raises(SceneError, match="slackens the FAM"):
        excited_case(scene.cases[0], FrfOptions(band=(2.0, 30.0), excitation="chirp", amplitude=DEFAULT_AMPLITUDE),
                     "s.yaml", "cases[0]")


def test_frf_end_to_end_writes_csv_summary_and_figures(tmp_path, capsys):
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    out = tmp_path / "out"
    rc = main(["frf", str(scene), "--controller", "pi_ff", "--band", "2:30", "--excitation", "chirp",
               "--set", "sim.duration=5.0", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [".famsim-run.json", "frf.csv", "m5_z1_bode.png", "summary.json", "transparency.png"]
    (entry,) = json.loads((out / "summary.json").read_text())["cases"]
    assert entry["controller"]["type"] == "pi_ff" and entry["excitation"]["type"] == "chirp"
    assert entry["excitation"]["periods_averaged"] == 7  # (5 s - 1 s lead-in) * 2 Hz - 1 to settle
    assert 15.0 < entry["transparency_hz"] <= 30.0
    rows = (out / "frf.csv").read_text().splitlines()
    assert rows[0].startswith("case,controller,f_hz,des_mag_db") and len(rows) == 1 + 15  # 2, 4, ... 30 Hz
    assert "m5_z1" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--band", "0.5:600"], "--band: 0.5:600: 600 Hz is not below the Nyquist frequency 500 Hz"),
    (["--band", "0.2:40", "--set", "sim.duration=5"], ("--band: 0.2:40: 0.2 Hz is below 3 / (the 4 s record "
                                                       "after the lead-in) = 0.75 Hz")),
    (["--amplitude", "0"], "--amplitude: 0: out of range; allowed: > 0 and < pressure.value (206840 Pa)"),
    (["--set", "cylinder.stroke=0.03", "--set", "sim.timestep=1e-4", "--amplitude", "1e5"],
     "--amplitude: 100000: the excitation drives the piston into the end stops"),
    (["--amplitude", "1.5e5", "--excitation", "chirp"], "--amplitude: 150000: the excitation slackens the FAM"),
    (["--set", "load.m=1,2"], "--set: load.m: famsim frf takes one value a key"),
    (["--input", "force", "--amplitude", "0"], "--amplitude: 0: out of range for a clevis force; allowed: > 0"),
    (["--input", "force", "--excitation", "chirp", "--amplitude", "20", "--set", "cylinder.stroke=0.03",
      "--set", "sim.timestep=1e-4"], "--amplitude: 20: the excitation drives the piston into the end stops"),
    (["--input", "force", "--excitation", "chirp", "--amplitude", "50"], "--amplitude: 50: the excitation slackens"),
])
def test_bad_frf_input_is_one_line_and_exit_2_with_nothing_written(tmp_path, capsys, args, message):
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    rc = main(["frf", str(scene), "--out", str(tmp_path / "out"), *args])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_a_scene_excitation_is_used_as_written(tmp_path):
    scene = parse_scene({"cases": [{"name": "a", "pressure": {"type": "steps", "amplitude": 1.5e4, "f1_hz": 2.0,
                                                              "f2_hz": 20.0, "seed": 3}}]}, "s.yaml")
    excited, where = excited_case(scene.cases[0], FrfOptions(), "s.yaml", "cases[0]")
    p = excited.pressure
    assert (p.type, p.amplitude, p.f1_hz, p.f2_hz, p.seed) == ("steps", 1.5e4, 2.0, 20.0, 3)
    assert excited.sim.duration == 3.0  # as the scene has it: its own excitation, its own record
    plain = excited_case(case(), FrfOptions(), "s.yaml", "cases[0]")[0]
    assert plain.pressure.type == "multisine" and plain.sim.duration == pytest.approx(1.0 + 5 / 0.5)
    assert where == ("s.yaml", "cases[0].pressure.amplitude")
    assert dataclasses.replace(excited, pressure=scene.cases[0].pressure, sim=scene.cases[0].sim) == scene.cases[0]


# ----------------------------------------------------------------------------- clevis-force input


def test_a_force_input_holds_the_pressure_and_shapes_the_clevis_force_like_the_excitation():
    cfg = PressureConfig(type="steps", value=2e5, amplitude=1e4, f1_hz=1.0, f2_hz=40.0, lead_in=1.0,
                         input="force", force_amplitude=7.0)
    assert pressure_at(cfg, 0.5) == pytest.approx(1e5)  # the same raised-cosine lead-in
    for t in (1.0, 1.2345, 3.9):
        assert pressure_at(cfg, t) == 2e5  # then held
        assert force_at(cfg, t) == 7.0 * excitation(cfg, t - 1.0)
    assert force_at(cfg, 0.999) == 0.0
    assert force_at(dataclasses.replace(cfg, input="pressure"), 2.0) == 0.0
    c = with_overrides(case(), pressure={"type": "steps", "input": "force"})
    assert compiled.supports(case()) and not compiled.supports(c)  # the Python loop writes the force


@pytest.mark.parametrize("change, message", [
    ({"type": "step"}, "cases[0].pressure.input: force needs an excitation pressure.type (chirp, multisine, "
                       "steps), not step"),
    ({"force_amplitude": 0.0}, "cases[0].pressure.force_amplitude"),
    ({"load": {"type": "mjcf", "file": "mjcf/loads/arm_1dof.xml", "origin": "fam_origin",
               "insertion": "fam_insertion"}}, "cases[0].pressure.input: force acts on the built-in mass-spring-damper"),
])
def test_a_bad_force_input_in_a_scene_is_one_line_and_exit_2(tmp_path, capsys, change, message):
    load = change.pop("load", {})
    pressure = {"type": "multisine", "input": "force", **change}
    scene = tmp_path / "s.yaml"
    scene.write_text(json.dumps({"cases": [{"name": "a", "pressure": pressure, **({"load": load} if load else {})}]}))
    rc = main(["run", str(scene), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def force_frf(table1):
    """m5_z1 under pi_ff, the pressure held and a 10 N multisine on the clevis (and the twin's mass)."""
    c = with_overrides(table1.case("m5_z1"), controller={"type": "pi_ff"})
    excited, where = excited_case(c, dataclasses.replace(SHORT, input="force"), "t", "m5_z1")
    assert excited.pressure.force_input and excited.pressure.force_amplitude == 10.0
    return run_case(excited, where)


def test_force_input_ideal_plant_matches_the_analytic_admittances(force_frf):
    r = force_frf
    keep = r.desired.coherence > 0.99
    assert keep.sum() >= 35  # of the 40 lines
    f = r.desired.f[keep]
    db, deg = est.db_deg(r.desired.h[keep] / desired_admittance(r.case, f))  # X / (F_FAM + F_e)
    assert np.max(np.abs(db)) < 0.2 and np.max(np.abs(deg)) < 2.0


def test_force_input_rig_agrees_with_the_linear_loop_model_within_1_db_below_its_transparency_band(force_frf):
    r = force_frf
    f_t = r.summary["transparency_hz"]
    assert 15.0 < f_t < 40.0  # pi_ff's band, as under the pressure input
    below = (r.desired.f <= f_t) & r.emulated.adequate
    assert below.sum() >= 15
    db, _ = est.db_deg(r.emulated.h[below] / r.emulated_lin[below])
    assert np.max(np.abs(db)) < 1.0
    assert r.summary["excitation"]["input"] == "force" and r.summary["excitation"]["amplitude_unit"] == "N"
