"""Sensor chain of the rig: load cell (noise, range, tare, low-pass) and LVDT (noise).

Noise is drawn for the whole run up front from a seeded generator (as Python floats: the tick
loop is Python), so a run is reproducible bit for bit and independent of how it is stepped.
"""

from __future__ import annotations

import math

import numpy as np

from famsim.config.scene import CaseConfig


class Butterworth2:
    """Second-order Butterworth low-pass, bilinear transform with pre-warping (biquad, DF2T)."""

    def __init__(self, cutoff_hz: float, dt: float) -> None:
        nyquist = 0.5 / dt
        if cutoff_hz >= nyquist:
            raise ValueError(f"filter cut-off {cutoff_hz:g} Hz must be below {nyquist:g} Hz")
        k = math.tan(math.pi * cutoff_hz * dt)
        q = 1.0 / math.sqrt(2.0)
        norm = 1.0 / (1.0 + k / q + k * k)
        self.b0 = k * k * norm
        self.b1 = 2.0 * self.b0
        self.b2 = self.b0
        self.a1 = 2.0 * (k * k - 1.0) * norm
        self.a2 = (1.0 - k / q + k * k) * norm
        self.z1 = self.z2 = 0.0
        self._primed = False

    def reset(self) -> None:
        self.z1 = self.z2 = 0.0
        self._primed = False

    def __call__(self, x: float) -> float:
        if not self._primed:  # start in steady state at the first sample
            self.z1 = x * (1.0 - self.b0)
            self.z2 = x * (self.b2 - self.a2)
            self._primed = True
        y = self.b0 * x + self.z1
        self.z1 = self.b1 * x - self.a1 * y + self.z2
        self.z2 = self.b2 * x - self.a2 * y
        return y


def load_cell_tare(case: CaseConfig) -> float:
    """The offset a tared load cell adds to its reading: the clevis weight it was zeroed with (N)."""
    return case.cylinder.clevis_mass * case.sim.gravity if case.sensors.tare else 0.0


class LoadCell:
    """Reading = true interface force + noise, clipped to full scale, tared, filtered."""

    def __init__(self, noise_rms: float, full_scale: float, tare: float, cutoff_hz: float | None,
                 dt: float, rng: np.random.Generator, n: int) -> None:
        self.full_scale, self.tare = full_scale, tare
        self.noise = _noise(rng, noise_rms, n)
        self.filter = Butterworth2(cutoff_hz, dt) if cutoff_hz else None

    def reset(self) -> None:
        if self.filter:
            self.filter.reset()

    def read(self, tick: int, force: float) -> float:
        f = force + self.noise.item(tick)
        fs = self.full_scale
        if f > fs:
            f = fs
        elif f < -fs:
            f = -fs
        f += self.tare
        return self.filter(f) if self.filter is not None else f


class Lvdt:
    def __init__(self, noise_rms: float, rng: np.random.Generator, n: int) -> None:
        self.noise = _noise(rng, noise_rms, n)

    def read(self, tick: int, x: float) -> float:
        return x + self.noise.item(tick)


def _noise(rng: np.random.Generator, rms: float, n: int) -> np.ndarray:
    """A sensor's noise at every tick, drawn up front from the case's seeded generator (none
    drawn when ``rms`` is 0). An array, 8 bytes a tick, read as Python floats with ``item``: as
    fast in the tick loop as a list, a quarter of its memory."""
    return rng.standard_normal(n) * rms if rms > 0 else np.zeros(n)
