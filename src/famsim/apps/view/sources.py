"""What the live view shows, behind one small protocol: a live :class:`Simulation` or a recording.

A source steps (or replays) one control tick at a time and answers, at a cost independent of
how long it has run: the latest frame to pose the 3D scene, the rows of the plot window (a
ring buffer), the NRMSE so far (:class:`famsim.metrics.response.RunningNrmse`) and the ζ_app
readouts (on a decimating buffer of the whole run, read every few seconds), and the Bode panel's
admittances (from the last RECORD_S / 2 to RECORD_S of the run, :mod:`famsim.apps.view.bode`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from famsim.apps.view.bode import FELT_CHUNK, RECORD_S, AdmittanceRecord, BodeData, estimate
from famsim.apps.view.buffers import DecimatingBuffer, RingBuffer
from famsim.config.scene import CaseConfig
from famsim.metrics.linear import linearized
from famsim.metrics.response import RunningNrmse, response_metrics
from famsim.records import COLUMNS
from famsim.sim.inputs import force_ticks
from famsim.sim.simulation import Simulation

WINDOW_S = 3.0  # plot window
HISTORY_ROWS = 4096  # the whole run, coarsening, for ζ_app
MOVED_M = 1e-6  # an error relative to the desired peak means something once x_des moved 1 µm
_T, _X_DES, _X_ACT = (COLUMNS.index(c) for c in ("t", "x_des", "x_act"))
_RECRUITED_PA = 1e3  # an MU above 1 kPa counts as recruited (bundles without a task)


@dataclass(frozen=True)
class Frame:
    """What the 3D scene is posed from."""

    row: np.ndarray  # one row of COLUMNS
    pressure: float  # FAM pressure now (the highest MU's for a bundle), Pa
    limb_qpos: tuple[np.ndarray, np.ndarray] | None = None  # emulated and desired limb
    mu_pressures: list[float] | None = None  # bundles


@dataclass(frozen=True)
class Zeta:
    act: float | None
    des: float | None
    lin: float | None


@dataclass(frozen=True)
class MuState:
    recruited: int
    efficiency: float | None  # bundle efficiency so far (hydraulic MUs), else None


class Source(Protocol):
    case: CaseConfig

    @property
    def dt(self) -> float: ...

    @property
    def time(self) -> float: ...

    @property
    def finished(self) -> bool: ...

    def step(self, n: int) -> int:
        """Advance up to ``n`` ticks; return how many (fewer: the end was reached)."""

    def reset(self) -> None:
        """Back to t = 0."""

    def frame(self) -> Frame: ...

    def window(self) -> np.ndarray:
        """Rows of the last WINDOW_S, oldest first."""

    def nrmse(self) -> float | None: ...

    def zeta(self) -> Zeta: ...

    def mus(self) -> MuState | None:
        """The motor units now, for a bundle; None otherwise."""

    def bode(self) -> BodeData:
        """The admittances estimated from the run so far (or why not yet)."""

    def close(self) -> None:
        """Done: let go of what the run holds (an external controller's link)."""


class _Metrics:
    """NRMSE so far (O(1) a row) and the coarsening history ζ_app is read from."""

    def __init__(self) -> None:
        self.nrmse = RunningNrmse()
        self.history = DecimatingBuffer(HISTORY_ROWS, 3)

    def reset(self) -> None:
        self.nrmse.reset()
        self.history.clear()

    def add(self, row) -> None:
        self.nrmse.add(row[_X_ACT], row[_X_DES])
        self.history.append((row[_T], row[_X_DES], row[_X_ACT]))

    def nrmse_value(self) -> float | None:
        return self.nrmse.value if self.nrmse.peak > MOVED_M else None

    def zeta(self, case: CaseConfig) -> Zeta:
        h = self.history.array()
        if len(h) < 20:
            return Zeta(None, None, None)
        act = response_metrics(h[:, 0], h[:, 2])["zeta_app"]
        des = response_metrics(h[:, 0], h[:, 1])["zeta_app"]
        lin = None
        if case.load.type == "msd":  # the linearization is of the mass-spring-damper
            lin = linearized(case, float(h[-1, 1]))["zeta_lin"]
        return Zeta(act, des, lin)


class LiveSource:
    """A :class:`Simulation` stepped one control tick at a time."""

    def __init__(self, case: CaseConfig) -> None:
        self.metrics = _Metrics()
        self.sim: Simulation | None = None
        self.restart(case)

    def restart(self, case: CaseConfig) -> None:
        """A fresh run of ``case`` (raises, changing nothing but an external controller's link,
        if it cannot be built)."""
        if self.sim is not None:
            self.sim.close()  # an external controller lets go of its port before the next binds it
        sim = Simulation(case)
        self.sim, self.case = sim, case
        self.rows = RingBuffer(round(WINDOW_S / sim.dt) + 1, len(COLUMNS))
        self.record = AdmittanceRecord(round(0.5 * RECORD_S / sim.dt))
        self._first = np.asarray(sim.sample())
        self.metrics.reset()

    def reset(self) -> None:
        self.sim.reset()
        self.rows.clear()
        self.record.clear()
        self.metrics.reset()

    def close(self) -> None:
        self.sim.close()

    def apply_live(self, case: CaseConfig) -> None:
        """Take ``case``'s pressure input and controller from the present tick on."""
        sim = self.sim
        if case.pressure != sim.case.pressure or case.controller != sim.case.controller:
            self.record.since = sim.tick  # another input or loop: the admittance estimate starts over
        if case.pressure != sim.case.pressure:
            sim.set_pressure(case.pressure)
        if case.controller != sim.case.controller:
            sim.set_controller(case.controller)

    @property
    def dt(self) -> float:
        return self.sim.dt

    @property
    def time(self) -> float:
        return float(self._row()[_T])

    @property
    def finished(self) -> bool:
        return self.sim.finished

    def step(self, n: int) -> int:
        sim, rows, metrics, record = self.sim, self.rows, self.metrics, self.record
        pressure, force = sim.pressure, sim.force
        for k in range(n):
            if sim.finished:
                return k
            p = pressure[sim.tick]  # the input of the tick about to be stepped (the record's pressure)
            f_e = 0.0 if force is None else force[sim.tick]
            row = sim.step()
            rows.append(row)
            metrics.add(row)
            record.append(p, row[_X_DES], row[_X_ACT], f_e)
            if record.unfelt >= FELT_CHUNK:  # a little at a time, not all at the next estimate
                record.rows(sim.case)
        return n

    def _row(self) -> np.ndarray:
        return self.rows.last() if len(self.rows) else self._first

    def frame(self) -> Frame:
        sim = self.sim
        row = self._row()
        p = sim.pressure[min(max(sim.tick - 1, 0), len(sim.pressure) - 1)]
        mu_p = None
        if sim.case.bundle.mu_fams or sim.task is not None:
            mu_p = sim.mu_pressures()
            p = max(mu_p)
        return Frame(row, p, sim.limb_qpos(), mu_p)

    def window(self) -> np.ndarray:
        return self.rows.array()

    def nrmse(self) -> float | None:
        return self.metrics.nrmse_value()

    def zeta(self) -> Zeta:
        return self.metrics.zeta(self.sim.case)

    def bode(self) -> BodeData:
        return estimate(self.record, self.sim.case)

    def mus(self) -> MuState | None:
        sim = self.sim
        if not sim.case.bundle.mu_fams:
            return None
        if sim.recruit is not None:
            recruited = sim.recruit.active
        else:
            recruited = sum(p > _RECRUITED_PA for p in sim.mu_pressures())
        energy = sim.energy()
        eta = energy["bundle"]["efficiency"] if energy else None
        return MuState(recruited, eta if eta is not None and math.isfinite(eta) else None)


class ReplaySource:
    """A recording of ``famsim run --record`` (:func:`famsim.records.load_recording`)."""

    def __init__(self, recording: dict) -> None:
        self.recording = recording
        self.case: CaseConfig = recording["case"]
        self.data: np.ndarray = recording["data"]
        self._dt = float(recording["dt"])
        self._q = recording.get("limb_qpos")
        self._window = round(WINDOW_S / self._dt) + 1
        self.metrics = _Metrics()
        self.record = AdmittanceRecord(round(0.5 * RECORD_S / self._dt))
        p = self.case.pressure  # a clevis-force input: the force of each tick, as the run had it
        self._force = force_ticks(p, self._dt, len(self.data)) if p.force_input else np.zeros(len(self.data))
        self.tick = 0
        self._fed = 0  # rows the metrics have seen: 0 .. _fed - 1
        self._catch_up()

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def duration(self) -> float:
        return float(self.data[-1, _T])

    @property
    def time(self) -> float:
        return float(self.data[self.tick, _T])

    @property
    def finished(self) -> bool:
        return self.tick >= len(self.data) - 1

    def _catch_up(self) -> None:
        """Feed the metrics up to the present row (from the start again after a seek back)."""
        if self._fed > self.tick + 1:
            self.metrics.reset()
            self.record.clear()
            self._fed = 0
        pressure, force = self.recording["pressure"], self._force
        for k in range(self._fed, self.tick + 1):
            row = self.data[k]
            self.metrics.add(row)
            self.record.append(float(pressure[k]), row[_X_DES], row[_X_ACT], float(force[k]))
        self._fed = self.tick + 1

    def step(self, n: int) -> int:
        done = min(n, len(self.data) - 1 - self.tick)
        self.tick += done
        self._catch_up()
        return done

    def close(self) -> None:
        pass  # a recording holds nothing

    def reset(self) -> None:
        self.seek(0.0)

    def seek(self, t: float) -> None:
        self.tick = min(max(round(t / self._dt), 0), len(self.data) - 1)
        self._catch_up()

    def frame(self) -> Frame:
        k = self.tick
        limb = None
        if self._q is not None:
            half = self._q.shape[1] // 2
            limb = (self._q[k, :half], self._q[k, half:])
        return Frame(self.data[k], float(self.recording["pressure"][k]), limb)

    def window(self) -> np.ndarray:
        return self.data[max(0, self.tick + 1 - self._window): self.tick + 1]

    def nrmse(self) -> float | None:
        return self.metrics.nrmse_value()

    def zeta(self) -> Zeta:
        return self.metrics.zeta(self.case)

    def bode(self) -> BodeData:
        return estimate(self.record, self.case)

    def mus(self) -> MuState | None:
        return None  # a recording keeps no MU state the plot could show
