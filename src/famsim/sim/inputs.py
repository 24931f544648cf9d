"""FAM pressure inputs P(t) (gauge, Pa), and the external clevis force F_e(t) (N) of
``pressure.input: force``."""

from __future__ import annotations

import functools
import math

import numpy as np

from famsim.config.profile import load_profile
from famsim.config.scene import PressureConfig

STEP_HOLDS_PER_F2 = 2.5  # `steps`: at least this many steps per period of f2 (spectral null beyond 2.5 f2)


def pressure_at(cfg: PressureConfig, t: float) -> float:
    """P(t): 0 before t0; then a step to ``value``, a ramp to it over ``ramp_time``, a sine
    of ``amplitude`` and ``frequency_hz`` about it (never below 0), the recorded profile
    (its own time axis, from t0), or an excitation about ``value`` (:func:`excitation`)."""
    if t < cfg.t0:
        return 0.0
    if cfg.type == "profile":
        tp, pp = load_profile(cfg.file)
        return float(np.interp(t - cfg.t0, tp, pp))
    tau = t - cfg.t0
    if cfg.type == "step":
        return cfg.value
    if cfg.type == "ramp":
        return cfg.value * min(tau / cfg.ramp_time, 1.0)
    if cfg.excitation:
        if tau < cfg.lead_in:  # raised cosine: no step that would ring the coupled mode
            return cfg.value * 0.5 * (1.0 - math.cos(math.pi * tau / cfg.lead_in))
        if cfg.force_input:  # the excitation is the clevis force: the pressure is held
            return cfg.value
        return max(0.0, cfg.value + cfg.amplitude * excitation(cfg, tau - cfg.lead_in))
    return max(0.0, cfg.value + cfg.amplitude * math.sin(2.0 * math.pi * cfg.frequency_hz * tau))


def force_at(cfg: PressureConfig, t: float) -> float:
    """F_e(t), N, positive pulling like the FAM: with ``input: force``, 0 until the lead-in is
    over, then the excitation of peak ``force_amplitude`` (:func:`excitation`); else 0."""
    tau = t - cfg.t0 - cfg.lead_in
    if not (cfg.force_input and cfg.excitation) or tau < 0.0:
        return 0.0
    return cfg.force_amplitude * excitation(cfg, tau)


def force_ticks(cfg: PressureConfig, dt: float, n: int) -> np.ndarray:
    """F_e held over each of ``n`` control ticks of ``dt`` (:func:`force_at` at their starts): the
    force a run applies, and what a record of it is analysed against."""
    return np.array([force_at(cfg, k * dt) for k in range(n)])


def excitation(cfg: PressureConfig, tau: float) -> float:
    """The unit-peak excitation at ``tau`` s after the lead-in, periodic in 1/f1:

    - ``chirp``: sin phi, phi = 2 pi f1 T (r^(tau/T) - 1) / ln r with T = 1/f1, r = f2/f1, a
      logarithmic sweep from f1 to f2 in each period;
    - ``multisine``: sum of sin(2 pi n f1 tau + phi_n) over every n f1 <= f2, phases phi_n
      uniform from ``seed``, scaled to unit peak over the period;
    - ``steps``: a maximum-length binary sequence of +-1 (the same power at every line n f1),
      2^b - 1 >= 2.5 f2 / f1 steps a period, held alike, from a starting point set by ``seed``.
    """
    period = 1.0 / cfg.f1_hz
    frac = (tau % period) / period + 1e-12  # tick times on a step edge fall alike every period
    if cfg.type == "chirp":
        r = cfg.f2_hz / cfg.f1_hz
        return math.sin(2.0 * math.pi * (r**frac - 1.0) / math.log(r))
    if cfg.type == "multisine":
        freqs, phases, peak = _multisine(cfg.f1_hz, cfg.f2_hz, cfg.seed)
        return float(np.sin(2.0 * math.pi * freqs * (frac * period) + phases).sum()) / peak
    levels = _steps(cfg.f1_hz, cfg.f2_hz, cfg.seed)
    return float(levels[int(frac * len(levels)) % len(levels)])


@functools.lru_cache(maxsize=8)
def _multisine(f1: float, f2: float, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Tone frequencies n f1 (n = 1 .. f2/f1), their phases, and the peak of their sum over a
    period, found on a grid 16 times finer than the highest tone (an inverse FFT)."""
    n = max(1, math.floor(f2 / f1 + 1e-9))
    phases = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, n)
    grid = 1 << max(6, math.ceil(math.log2(16 * n)))
    spectrum = np.zeros(grid, complex)
    spectrum[1:n + 1] = np.exp(1j * phases)
    peak = float(np.max(np.abs(np.fft.ifft(spectrum).imag))) * grid
    return f1 * np.arange(1, n + 1), phases, peak


@functools.lru_cache(maxsize=8)
def _steps(f1: float, f2: float, seed: int) -> np.ndarray:
    # scipy.signal takes longer to import (~0.6 s) than famsim's whole start-up beside it: only
    # a `steps` excitation pays for it
    from scipy.signal import max_len_seq

    bits = max(2, math.ceil(math.log2(STEP_HOLDS_PER_F2 * f2 / f1 + 1.0)))
    sequence = 2.0 * max_len_seq(bits)[0] - 1.0
    return np.roll(sequence, -(seed % len(sequence)))
