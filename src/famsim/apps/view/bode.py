"""The view's Bode panel: the admittance emulated so far, from the run's own record (docs/model.md §9.1).

A source keeps the last RECORD_S / 2 to RECORD_S of the FAM pressure input (or the clevis force
of ``pressure.input: force``), x_des and x_act, one row a tick (:class:`AdmittanceRecord`).
Every few seconds the panel estimates from it, with famsim frf's estimator
(:func:`famsim.metrics.frf.admittance`, the input as the reference, on whole periods of it after
its lead-in and one settling period, exactly as :func:`famsim.apps.frf.run_case` segments a
record): the emulated admittance x_act / F and the desired one x_des / F, F the FAM force (plus
the external one, if that is the input) recomputed from the record
(:func:`famsim.metrics.frf.felt_force`), beside the analytic ``1 / (m s^2 + c s + k)`` and the
linear loop model's prediction (:mod:`famsim.metrics.loop`).
Only lines whose coherence makes the estimate good to MAX_RANDOM_ERROR are shown: until there
are two periods to average, or where the input does not excite, the panel says so instead.

The felt force is computed for each row once, a few hundred rows at a time as the run steps
(:data:`FELT_CHUNK`), so an estimate costs the same however long the run has gone and none of
its work piles up in one frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from famsim.config.scene import CaseConfig
from famsim.metrics import frf as est
from famsim.metrics.loop import desired_admittance, emulated_admittance, operating_point
from famsim.model.parameters import fam_vector

RECORD_S = 24.0  # the record's longest span: 6 to 12 periods of the default 0.5 Hz excitation
MIN_AVERAGES = 2  # periods averaged before anything is shown (coherence needs more than one)
FELT_CHUNK = 200  # rows whose felt forces a live source computes at once while stepping
_P, _X_DES, _X_ACT, _F_DES, _F_ACT, _F_E = range(6)


class AdmittanceRecord:
    """The last ``keep`` to ``2 keep`` ticks of pressure, x_des, x_act, the force each x felt
    and the external force (``pressure.input: force``, else 0), contiguous: when the array
    fills, its older half is dropped in one copy. ``first`` is the tick of row 0; ``since`` the
    tick from which the present input and controller hold."""

    def __init__(self, keep: int) -> None:
        self.keep = keep
        self.data = np.empty((2 * keep, 6))
        self.clear()

    def clear(self, tick: int = 0) -> None:
        self.n, self.first, self.since, self._felt = 0, tick, tick, 0
        self.models: tuple | None = None  # (case, f, analytic, linear model) of the last estimate
        self._fam: tuple | None = None  # (case, its fam_vector)

    @property
    def unfelt(self) -> int:
        """Rows whose felt forces are still to compute."""
        return self.n - self._felt

    def __len__(self) -> int:
        return self.n

    def append(self, p: float, x_des: float, x_act: float, f_e: float = 0.0) -> None:
        if self.n == len(self.data):
            drop = self.n - self.keep
            self.data[: self.keep] = self.data[drop: self.n]
            self.n, self.first, self._felt = self.keep, self.first + drop, max(self._felt - drop, 0)
        self.data[self.n, :3] = p, x_des, x_act
        self.data[self.n, _F_E] = f_e
        self.n += 1

    def rows(self, case: CaseConfig) -> np.ndarray:
        """The rows held, their felt forces computed up to date (only the new rows' are): the FAM
        force at each x, plus the external force where the input is one (as famsim frf has it)."""
        j, n = self._felt, self.n
        if j < n:
            if self._fam is None or self._fam[0] != case:
                self._fam = (case, fam_vector(case))
            prm, d = self._fam[1], self.data
            before = max(j - 1, 0)  # the force at row j blends in the pressure of row j - 1
            p = d[before:n, _P]
            d[j:n, _F_DES] = est.felt_force(case, p, d[before:n, _X_DES], prm)[j - before:]
            d[j:n, _F_ACT] = est.felt_force(case, p, d[before:n, _X_ACT], prm)[j - before:]
            if case.pressure.force_input:
                applied = est.applied_force(case, d[before:n, _F_E])[j - before:]
                d[j:n, _F_DES] += applied
                d[j:n, _F_ACT] += applied
            self._felt = n
        return self.data[:n]


@dataclass(frozen=True)
class BodeData:
    """What the panel shows: at the lines ``f``, the estimates (NaN where not good enough), the
    analytic desired admittance and the linear loop model's emulated one; and a status line."""

    status: str
    f: np.ndarray | None = None
    emulated: np.ndarray | None = None  # complex, m/N
    desired: np.ndarray | None = None
    analytic: np.ndarray | None = None
    model: np.ndarray | None = None  # None: no operating point to linearize about
    coherence_emu: np.ndarray | None = None
    coherence_des: np.ndarray | None = None
    min_coherence: float | None = None
    averages: int = 0
    span: tuple[int, int] | None = None  # the ticks used: [start, stop)

    @property
    def ready(self) -> bool:
        return self.f is not None


def estimate(record: AdmittanceRecord, case: CaseConfig) -> BodeData:
    """The panel's data from ``record`` of ``case`` (its present input and controller)."""
    seg = est.segments(case)
    if isinstance(seg, str):
        return BodeData(f"Bode: {seg}")
    rate, period = case.controller.rate_hz, seg.period
    # whole periods, aligned on the input's own (as famsim frf cuts them), from a settling period
    # after the input (and the controller) last changed, within what the record still holds
    start = max(seg.start, record.since + period, record.first)
    start = seg.start + math.ceil((start - seg.start) / period) * period
    stop = record.first + len(record)
    averages = max(stop - start, 0) // period
    if averages < MIN_AVERAGES:
        need_t = (start + MIN_AVERAGES * period) / rate
        return BodeData(f"Bode: not enough data yet: {averages} of {MIN_AVERAGES} periods of "
                        f"{period / rate:g} s to average (at t = {need_t:.1f} s)")
    rows = record.rows(case)
    use = slice(start - record.first, start - record.first + averages * period)
    d = rows[use]
    args = (rate, period, seg.band)
    ref = d[:, _F_E] if case.pressure.force_input else d[:, _P]  # the excitation, as famsim frf's
    emu = est.admittance(ref, d[:, _F_ACT], d[:, _X_ACT], *args)
    des = est.admittance(ref, d[:, _F_DES], d[:, _X_DES], *args)
    good_emu, good_des = emu.adequate, des.adequate
    f = emu.f
    analytic, model = _models(record, case, f)
    status = (f"Bode: {averages} periods of {period / rate:g} s averaged; emulated good on "
              f"{int(good_emu.sum())} of {len(f)} lines, desired on {int(good_des.sum())}")
    if len(f) > 1:  # famsim frf's criterion, on the lines both estimates are good on
        f_t, by = est.transparency_band(f, emu.h / des.h, good_emu & good_des)
        band = "below the lowest line" if f_t is None else f"{f_t:.1f} Hz"
        status += f"; transparency band {band} ({by})"
    if not good_emu.any():
        status = (f"Bode: not enough data yet: no line coherent enough (needs "
                  f"{est.min_coherence(averages):.3f}) over {averages} periods")
    return BodeData(status, f, np.where(good_emu, emu.h, np.nan), np.where(good_des, des.h, np.nan),
                    analytic, model, emu.coherence, des.coherence,
                    est.min_coherence(averages), averages,
                    (start, start + averages * period))


def _models(record: AdmittanceRecord, case: CaseConfig,
            f: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The analytic desired admittance and the linear loop model's emulated one at ``f`` (None
    without an operating point), kept on the record while the case and lines stay the same."""
    last = record.models
    if last is None or not (np.array_equal(last[1], f) and last[0] == case):
        op = operating_point(case)
        last = record.models = (case, f, desired_admittance(case, f),
                                emulated_admittance(case, f, op) if op.lifts else None)
    return last[2], last[3]


def bode_curves(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|h| in dB re 1 m/N and its phase in degrees, unwrapped along frequency over the lines
    it has (NaN elsewhere)."""
    mag = np.full(len(h), np.nan)
    phase = np.full(len(h), np.nan)
    ok = np.isfinite(h)
    if ok.any():
        mag[ok] = 20.0 * np.log10(np.abs(h[ok]))
        phase[ok] = np.degrees(np.unwrap(np.angle(h[ok])))
    return mag, phase
