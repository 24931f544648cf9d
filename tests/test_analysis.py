"""Metrics against hand-computable signals."""

import math

import numpy as np
import pytest

from conftest import case
from famsim.metrics.response import delay_s, emulation_metrics, response_metrics, step_start
from famsim.metrics.linear import linearized


def _second_order_step(zeta, wn, t, x_inf=0.01):
    wd = wn * math.sqrt(1 - zeta**2)
    return x_inf * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))


def test_step_metrics_of_a_second_order_system():
    t = np.arange(0, 3.0, 1e-3)
    zeta, wn = 0.2, 30.0
    m = response_metrics(t, _second_order_step(zeta, wn, t))
    wd = wn * math.sqrt(1 - zeta**2)
    assert m["x_ss"] == pytest.approx(0.01, rel=1e-6)
    assert m["overshoot_pct"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-3)
    assert m["t_peak"] == pytest.approx(math.pi / wd, abs=1e-3)
    assert m["wd_rad_s"] == pytest.approx(wd, rel=5e-3)
    assert m["zeta_app"] == pytest.approx(zeta, rel=2e-3)
    assert m["wn_app"] == pytest.approx(wn, rel=5e-3)
    assert m["t_settle_2pct"] == pytest.approx(4 / (zeta * wn), rel=0.25)


def test_wd_from_the_peak_time_when_the_undershoot_is_below_the_floor():
    """zeta = 0.75: a 2.8 % overshoot, then an undershoot of 0.08 % (OS squared), under the
    0.2 % floor: one significant extremum. Its time is half a damped period after the step."""
    t = np.arange(0, 3.0, 1e-3)
    zeta, wn = 0.75, 30.0
    wd = wn * math.sqrt(1 - zeta**2)
    m = response_metrics(t, _second_order_step(zeta, wn, t))
    assert m["wd_method"] == "peak_time"
    assert m["wd_rad_s"] == pytest.approx(wd, rel=5e-3)  # pi / t_peak, t_peak to the 1 ms sample
    assert m["zeta_app"] == pytest.approx(zeta, rel=2e-3)
    assert m["wn_app"] == pytest.approx(wn, rel=5e-3)
    # a step at t0 = 0.2 s: the peak time counts from the step
    late = np.where(t < 0.2, 0.0, _second_order_step(zeta, wn, np.maximum(t - 0.2, 0.0)))
    m = response_metrics(t, late, t0=0.2)
    assert m["wd_method"] == "peak_time" and m["wd_rad_s"] == pytest.approx(wd, rel=5e-3)
    # no step time (a ramp): no estimate from one peak
    m = response_metrics(t, late, t0=None)
    assert m["wd_rad_s"] is None and m["wd_method"] is None
    # two significant extrema: the half periods between them
    m = response_metrics(t, _second_order_step(0.2, wn, t))
    assert m["wd_method"] == "extrema"


def test_overdamped_response_has_no_ringing_metrics():
    t = np.arange(0, 3.0, 1e-3)
    m = response_metrics(t, 0.01 * (1 - np.exp(-5 * t)))
    assert m["overshoot_pct"] == 0.0 and m["wd_rad_s"] is None and m["zeta_app"] is None
    assert m["wd_method"] is None


def test_one_step_is_told_from_a_staircase_a_ramp_and_a_multisine():
    """Step metrics mean something only for a response to one step: a sharp step, a filled one
    (a first-order rise, tau = 0.27 s, in a 3 s record), a step down, a step on a 3 % pre-step
    and a 0.5 s ramp are steps, from where they begin, also under a rig's pressure noise; a two-
    or three-level staircase, a pulse before the step, a ramp over the record, a step too late to
    settle, one within its noise, a record that starts mid-fill, a multisine and a constant are
    not."""
    t = np.arange(3001) * 1e-3
    noise = np.random.default_rng(1).normal(0.0, 500.0, len(t))  # 0.5 kPa
    sharp = np.where(t >= 0.2, 1.5e5, 0.0)
    filled = np.where(t >= 0.2, 1.5e5 * (1.0 - np.exp(-(t - 0.2) / 0.27)), 0.0)
    assert step_start(t, sharp) == pytest.approx(0.199, abs=1e-9)
    assert 0.2 <= step_start(t, filled) < 0.205  # within 1 % of the change from its start
    for u in (sharp / 3.5 + noise, filled + noise, 1.5e5 - sharp + noise):  # 43 kPa; a step down
        assert 0.195 <= step_start(t, u) < 0.21
    pre_step = np.where(t >= 0.1, 4.5e3, 0.0) + np.where(t >= 1.0, 1.5e5, 0.0)
    assert step_start(t, pre_step) == pytest.approx(0.999)
    assert 0.2 <= step_start(t, 1e5 * np.clip((t - 0.2) / 0.5, 0.0, 1.0)) < 0.21
    stairs = [sum(np.where(t >= a, 5e4, 0.0) for a in at) for at in ((0.5, 1.0), (0.3, 0.6, 0.9))]
    pulse = np.where((t > 0.2) & (t < 0.3), 1.5e5, 0.0) + np.where(t >= 0.5, 1.5e5, 0.0)
    multisine = 1.5e5 + 6e4 * (np.sin(2 * np.pi * 1.0 * t) + np.sin(2 * np.pi * 7.0 * t)) / 2
    late, tiny = np.where(t >= 2.9, 1.5e5, 0.0), 1e5 + np.where(t >= 0.2, 100.0, 0.0) + noise
    mid_fill = 1.5e5 * (1.0 - 0.61 * np.exp(-t / 0.27))
    others = (*stairs, pulse, 1e5 * t, late, tiny, mid_fill, multisine, np.full_like(t, 1e5))
    for i, u in enumerate(others):
        assert step_start(t, u) is None, i
    # a step whose input overshoots by more than 5 % of its change is not a clean step either
    assert step_start(t, sharp + np.where((t > 0.2) & (t < 0.3), 1.5e4, 0.0)) is None
    assert step_start(t[:50], np.where(t[:50] >= 0.02, 1.0, 0.0)) == pytest.approx(0.019)  # a short record


def test_delay_recovers_a_known_lag():
    t = np.arange(0, 2.0, 1e-3)
    x = _second_order_step(0.2, 30.0, t)
    lagged = _second_order_step(0.2, 30.0, np.clip(t - 0.0072, 0, None))
    assert delay_s(t, lagged, x) == pytest.approx(0.0072, abs=2e-4)
    assert delay_s(t, x, lagged) == pytest.approx(-0.0072, abs=2e-4)
    em = emulation_metrics(t, lagged, x)
    assert em["max_abs_err_m"] == pytest.approx(np.max(np.abs(lagged - x)))
    assert em["nrmse"] == pytest.approx(np.sqrt(np.mean((lagged - x) ** 2)) / np.max(x))


def test_linearized_apparent_damping_matches_design_notes():
    """docs/model.md §3: zeta_app ~ 0.71 / 0.28 / 0.14 for m = 5 with zeta = 5 / 2 / 1."""
    for zeta, expected in ((5.0, 0.71), (2.0, 0.28), (1.0, 0.14)):
        lin = linearized(case(zeta=zeta), 0.011)
        assert 6100 < lin["k_fam"] < 6500
        assert lin["zeta_lin"] == pytest.approx(expected, abs=0.015)


def test_sine_metrics_of_a_hand_made_sinusoid():
    """x_des = 3 mm sin(w t) + 5 mm, x_act = 0.9 x 3 mm sin(w t - 20 deg) + 5 mm + a 2nd
    harmonic: gain 0.9, phase -20 deg at the drive; the tracking RMS is the error's own RMS,
    |0.9 e^{-i 20 deg} - 1| x 3 mm / sqrt 2 with the harmonic's 0.2 mm / sqrt 2 beside it."""
    from famsim.metrics.sinusoid import sine_metrics

    f, a = 1.5, 3e-3
    t = np.arange(0, 4.0 + 1e-9, 1e-3)
    w, phi = 2 * math.pi * f, math.radians(-20.0)
    x_des = a * np.sin(w * t) + 5e-3
    x_act = 0.9 * a * np.sin(w * t + phi) + 5e-3 + 0.2e-3 * np.sin(2 * w * t)
    x_act[:500] += 2e-3 * np.exp(-t[:500] / 0.05)  # a start-up transient, inside the settling half
    m = sine_metrics(t, x_act, x_des, f)
    assert m["periods"] == 3 and m["t_start"] == pytest.approx(4.0 - 3 / f, abs=1e-3)  # whole periods in 2-4 s
    assert m["amplitude_des_m"] == pytest.approx(a, rel=1e-9)
    assert m["amplitude_act_m"] == pytest.approx(0.9 * a, rel=1e-9)
    assert m["gain"] == pytest.approx(0.9, rel=1e-9)
    assert m["phase_deg"] == pytest.approx(-20.0, abs=1e-7)
    err = abs(0.9 * np.exp(1j * phi) - 1) * a
    assert m["tracking_rms_m"] == pytest.approx(math.sqrt(err**2 / 2 + 0.2e-3**2 / 2), rel=1e-3)


def test_sine_metrics_need_a_whole_settled_period():
    from famsim.metrics.sinusoid import sine_metrics

    t = np.arange(0, 1.0 + 1e-9, 1e-3)
    x = np.sin(2 * math.pi * 0.5 * t)  # 0.5 Hz: a period is 2 s, the settled half is 0.5 s
    m = sine_metrics(t, x, x, 0.5)
    assert m["gain"] is None and m["periods"] is None and m["frequency_hz"] == 0.5
