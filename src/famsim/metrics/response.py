"""Metrics of recorded responses (docs/model.md §7). Reads arrays only; integrates nothing.

Conventions: ``x_ss`` is the mean over the last 2 % of the record (at least 10 samples), so
sensor noise does not set it; times are from the start of the record; overshoot and ringing
count only above 0.2 % of x_ss (and 5x the final noise); a metric a response does not have (no
overshoot, fewer than two extrema) is ``None``, and so is every metric that cannot mean anything
(a response that never moved; step metrics of one that ends where it started).
"""

from __future__ import annotations

import math

import numpy as np


def _tail(x: np.ndarray) -> np.ndarray:
    return x[-max(10, len(x) // 50):]


def final_value(x: np.ndarray) -> float:
    """The mean over the last 2 % of the record (at least 10 samples): ``x_ss``."""
    return float(np.mean(_tail(x)))


def _extrema(t: np.ndarray, y: np.ndarray, floor: float) -> list[tuple[float, float]]:
    """Alternating local extrema (t, y) of y about zero whose |y| exceeds ``floor``."""
    out: list[tuple[float, float]] = []
    sign = np.sign(y)
    start = 0
    for k in range(1, len(y) + 1):  # one extremum per lobe between zero crossings
        if k == len(y) or sign[k] != sign[start]:
            lobe = slice(start, k)
            j = start + int(np.argmax(np.abs(y[lobe])))
            if abs(y[j]) > floor and sign[j] != 0 and j not in (0, len(y) - 1):
                if out and np.sign(out[-1][1]) == sign[j]:
                    if abs(y[j]) > abs(out[-1][1]):
                        out[-1] = (float(t[j]), float(y[j]))
                else:
                    out.append((float(t[j]), float(y[j])))
            start = k
    return out


NOISE_FLOOR = 1e-4  # of a signal's range: the noise of a noise-free (simulated) signal


def noise_sigma(y: np.ndarray) -> float:
    """The white-noise level of a sampled signal: var(y[k+1] - 2 y[k] + y[k-1]) = 6 sigma^2 (the
    median absolute deviation, so steps and spikes do not count), at least NOISE_FLOOR of its
    range."""
    d2 = np.diff(y, 2)
    mad = float(np.median(np.abs(d2 - np.median(d2)))) * 1.4826
    span = float(np.ptp(y)) or 1.0
    return max(mad / math.sqrt(6.0), NOISE_FLOOR * span)


STEP_LEVELS = np.linspace(0.1, 0.9, 9)  # progress levels of an input's transition


def step_start(t: np.ndarray, u: np.ndarray, tol: float = 0.05) -> float | None:
    """When the input ``u`` makes its one step (s), or None if it is not one step from rest in the
    first half of the record, so that a response to it has no step metrics (a multisine, a
    staircase, a ramp over the record, a step too late to settle, or one within its noise).

    With u0 the median of the first 2 % of the record, u1 its final value and the progress
    q = (u - u0) / (u1 - u0) (a step up or down alike), one step is: a change of at least 20x the
    noise (:func:`noise_sigma`); q within ``tol`` (plus 4 sigma) of [0, 1] throughout; q leaving 0
    in the first half of the record and settling at 1 within half of what is left after; and one
    edge, not a staircase: q (a running mean over 1 % of the record) passes 10 %, 20 %, ... 90 %
    with no gap between two of them longer than 40 % of the whole 10-90 % rise (a first-order fill
    spends at most 31 % there, a two- or three-level staircase at least half), and not back below
    50 % after it passed 90 %. The start is where q was last within 1 % (or 4 sigma) of
    the level it rose from."""
    n, head = len(u), max(10, len(u) // 50)
    sigma = noise_sigma(u)
    u0, u1 = float(np.median(u[:head])), final_value(u)
    change = u1 - u0
    if abs(change) < 20.0 * sigma:
        return None
    q = (u - u0) / change
    band = tol + 4.0 * sigma / abs(change)
    if float(q.min()) < -band or float(q.max()) > 1.0 + band:
        return None
    left = np.flatnonzero(q > band)
    away = np.flatnonzero(np.abs(q - 1.0) > band)
    if not left.size or not away.size:  # never away from one of its ends: no step from rest
        return None
    t_start, t_end = float(t[left[0]]), float(t[-1])
    late = t_start - float(t[0]) > 0.5 * (t_end - float(t[0]))
    if late or float(t[away[-1]]) - t_start > 0.5 * (t_end - t_start):  # no time left to settle
        return None
    w = max(1, n // 100)
    smooth = np.convolve(q, np.ones(w) / w, mode="same")
    k = np.array([int(np.argmax(smooth >= a)) for a in STEP_LEVELS])
    first = t[k]
    if first[-1] > first[0] and float(np.diff(first).max()) > 0.4 * float(first[-1] - first[0]):
        return None  # a pause in the rise: a staircase
    after = smooth[k[-1]:n - w]
    if after.size and float(after.min()) < 0.5:
        return None  # back down after it rose: more than one edge
    before = q[max(0, left[0] - head): left[0]]  # the level it rose from (a pre-step too)
    base = float(np.median(before)) if before.size else 0.0
    at_rest = np.flatnonzero(np.abs(q[: left[0]] - base) <= max(0.2 * tol, 4.0 * sigma / abs(change)))
    return float(t[at_rest[-1]]) if at_rest.size else float(t[0])


def response_metrics(t: np.ndarray, x: np.ndarray, still: float = 0.0,
                     t0: float | None = 0.0) -> dict[str, float | None]:
    """Step-response metrics of x(t) (docs/model.md §7), the step at ``t0`` from rest (None: not
    a step, e.g. a ramp, and no ``peak_time`` estimate).

    ``still`` (m): a response whose excursion from its start never exceeds it has not moved, and
    has no step or ringing metrics (a 4 um rope stretch would read as a 14000 % overshoot); one
    whose x_ss is within it of the start made no step: no overshoot, settling time or zeta.
    ``wd_method`` says how ``wd_rad_s`` was found: ``extrema`` (pi over the mean half period
    between successive significant extrema) or ``peak_time`` (pi / (t_peak - t0), exact for a
    second-order step response from rest, when the overshoot is the only significant extremum)."""
    x_ss = final_value(x)
    k_peak = int(np.argmax(x))
    x_peak = float(x[k_peak])
    if float(np.max(np.abs(x - x[0]))) <= still:
        return {"x_ss": x_ss, "x_peak": x_peak, "overshoot_pct": None, "t_peak": None,
                "t_settle_2pct": None, "wd_rad_s": None, "wd_method": None, "zeta_app": None, "wn_app": None}
    scale = abs(x_ss) if x_ss else float(np.max(np.abs(x))) or 1.0
    # What rises above this floor (5x the noise of the final segment, and at least 0.2 % of
    # x_ss) is ringing; sub-0.2 % wiggles of a noisy, filtered loop are not an oscillation.
    floor = max(5.0 * float(np.std(_tail(x))), 2e-3 * scale)
    overshoot = 100.0 * (x_peak - x_ss) / scale if x_peak - x_ss > floor else 0.0
    outside = np.flatnonzero(np.abs(x - x_ss) > 0.02 * scale)
    t_settle = float(t[min(outside[-1] + 1, len(t) - 1)]) if outside.size else float(t[0])
    ext = _extrema(t, x - x_ss, floor)
    wd, method = None, None
    if len(ext) >= 2:
        half_periods = np.diff([e[0] for e in ext])
        wd, method = math.pi / float(np.mean(half_periods)), "extrema"
    if abs(x_ss - float(x[0])) <= still:  # no step to overshoot or settle on
        overshoot = t_settle = None
    elif wd is None and overshoot and t0 is not None and t[k_peak] > t0:  # one significant peak, half a period after the step
        wd, method = math.pi / float(t[k_peak] - t0), "peak_time"
    zeta = None
    if overshoot is not None and 0.0 < overshoot < 100.0 and ext:  # beyond 100 % it is no step
        ln_os = math.log(overshoot / 100.0)
        zeta = -ln_os / math.sqrt(math.pi**2 + ln_os**2)
    wn = wd / math.sqrt(1.0 - zeta**2) if wd is not None and zeta is not None else None
    return {"x_ss": x_ss, "x_peak": x_peak, "overshoot_pct": overshoot,
            "t_peak": float(t[k_peak]), "t_settle_2pct": t_settle, "wd_rad_s": wd, "wd_method": method,
            "zeta_app": zeta, "wn_app": wn}


def _aligned(x: np.ndarray, to: int = 64) -> np.ndarray:
    """``x`` copied to an address that is a multiple of ``to`` bytes: BLAS's dot product sums in an
    order that depends on where its operands start, so that the same record would otherwise give
    delays a few ulp apart from one run to the next as the allocator places the arrays."""
    buf = np.empty(len(x) + to // x.itemsize, dtype=x.dtype)
    start = (-buf.ctypes.data % to) // x.itemsize
    out = buf[start:start + len(x)]
    out[:] = x
    return out


def delay_s(t: np.ndarray, x_act: np.ndarray, x_des: np.ndarray, max_lag_s: float = 0.05) -> float:
    """Lag of x_act behind x_des (s, > 0 = actual lags) maximizing their cross-correlation
    (Pearson over the overlap, parabolic refinement around the best sample lag).

    The search is kept within +-max_lag_s, well under a half period of the coupled mode
    (~90 ms here), so that a ringing response cannot lock onto the wrong cycle."""
    dt = float(t[1] - t[0])
    n = len(t)
    max_lag = min(int(round(max_lag_s / dt)), n // 2)
    a = _aligned(x_act - x_act.mean())
    b = _aligned(x_des - x_des.mean())
    lags = np.arange(-max_lag, max_lag + 1)
    corr = np.empty(len(lags))
    for j, lag in enumerate(lags):
        aa = a[lag:] if lag >= 0 else a[:lag]
        bb = b[:n - lag] if lag >= 0 else b[-lag:]
        den = math.sqrt(float(aa @ aa) * float(bb @ bb))
        corr[j] = float(aa @ bb) / den if den > 0 else 0.0
    j = int(np.argmax(corr))
    frac = 0.0
    if 0 < j < len(lags) - 1:
        c0, c1, c2 = corr[j - 1], corr[j], corr[j + 1]
        den = c0 - 2 * c1 + c2
        frac = 0.5 * (c0 - c2) / den if den < 0 else 0.0
    return (lags[j] + frac) * dt


def emulation_metrics(t: np.ndarray, x_act: np.ndarray, x_des: np.ndarray) -> dict[str, float]:
    """Emulation error of the piston x_act against the desired (direct-coupled) x_des."""
    err = x_act - x_des
    peak = float(np.max(np.abs(x_des))) or 1.0
    tail = err[-max(10, len(err) // 5):]  # the last 20 %: what noise leaves after settling
    return {"nrmse": float(np.sqrt(np.mean(err**2)) / peak),
            "delay_ms": 1e3 * delay_s(t, x_act, x_des),
            "max_abs_err_m": float(np.max(np.abs(err))),
            "settled_rms_err_m": float(np.sqrt(np.mean(tail**2)))}


class RunningNrmse:
    """The NRMSE of :func:`emulation_metrics`, kept up to date one sample at a time (O(1) each):
    for a live view over a run of any length."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.n, self.sum_sq, self.peak = 0, 0.0, 0.0

    def add(self, x_act: float, x_des: float) -> None:
        self.n += 1
        self.sum_sq += (x_act - x_des) ** 2
        self.peak = max(self.peak, abs(x_des))

    @property
    def value(self) -> float | None:
        """NRMSE so far, or None before the desired response has moved."""
        if self.n == 0 or self.peak == 0.0:
            return None
        return math.sqrt(self.sum_sq / self.n) / self.peak
