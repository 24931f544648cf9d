"""Position controllers that make the piston follow the emulated load (docs/model.md §5-6, 9).

``pi`` is the paper's baseline: u = Kp e + Ki int(e), e = x_ref - x_meas, saturated at +-u_max
with conditional integration (no wind-up). ``pi_ff`` adds velocity feed-forward from the
emulated load, u_ff = v_ff / g_v, with g_v the valve's velocity gain (m/s per V) of the
reduced-order cylinder at zero load, and v_ff = v_ref + T_lead a_ref led by the spool's own
lag T_lead = 2 zeta_v / omega_v: the loop delay otherwise acts as negative damping k_F T
against the stiff FAM (docs/model.md §9). ``replay`` holds a recorded valve command, tick by
tick (open loop, for identification: :mod:`famsim.fit`). Each of them can delay its command by
``controller.delay_s`` (a transport delay: whole ticks and a linear blend of the two ticks around
a fraction of one).

Any other controller is a plug-in (``controller.type: module:Class`` or ``file.py:Class``) of
the :class:`Controller` protocol, or ``external``: the same protocol answered by another process
over UDP (:mod:`famsim.sim.external`, :mod:`famsim.bridge`).
"""

from __future__ import annotations

import copy
import math
import traceback
from collections import deque
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from famsim.bridge import Command, Measurement, as_command
from famsim.config.profile import load_command
from famsim.config.scene import CaseConfig, ControllerConfig
from famsim.errors import FamsimError, PluginError
from famsim.physics import hydraulics as hy
from famsim.config import plugins
from famsim.sim.external import ExternalController

__all__ = ["Command", "Controller", "Measurement", "PositionController", "ReplayController", "RigInfo",
           "make_controller"]


class CommandDelay:
    """A transport delay of ``delay_s`` on a command sampled every ``dt``: the command of
    ``n`` ticks ago blended linearly with the one before it, delay_s = (n + f) dt; the valve was
    centred (0 V) before the run."""

    def __init__(self, delay_s: float, dt: float) -> None:
        ticks = delay_s / dt
        self.whole = math.floor(ticks + 1e-9)
        self.frac = max(0.0, ticks - self.whole)
        self.reset()

    def reset(self) -> None:
        self.past = deque([0.0] * (self.whole + 2), maxlen=self.whole + 2)

    def __call__(self, u: float) -> float:
        self.past.append(u)
        return (1.0 - self.frac) * self.past[-1 - self.whole] + self.frac * self.past[-2 - self.whole]


class PositionController:
    def __init__(self, cfg: ControllerConfig, cyl: np.ndarray, dt: float) -> None:
        self.kp, self.ki, self.dt = cfg.kp, cfg.ki, dt
        self.u_max = float(cyl[hy.U_MAX])
        self.feedforward = cfg.type == "pi_ff"
        lag = 2.0 * cyl[hy.ZETA_V] / cyl[hy.OMEGA_V]
        self.lead = lag if cfg.ff_lead_s is None else cfg.ff_lead_s
        self.gain_up = hy.valve_velocity(1.0, 0.0, cyl)  # m/s per V, extending
        self.gain_down = -hy.valve_velocity(-1.0, 0.0, cyl)  # retracting
        self.delay = CommandDelay(cfg.delay_s, dt) if cfg.delay_s > 0.0 else None
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        if self.delay is not None:
            self.delay.reset()

    def state(self) -> float | tuple:
        if self.delay is None:
            return self.integral
        return self.integral, tuple(self.delay.past)

    def set_state(self, state: float | tuple) -> None:
        if self.delay is None:
            self.integral = state
        else:
            self.integral, past = state
            self.delay.past = deque(past, maxlen=self.delay.past.maxlen)

    def command(self, x_ref: float, v_ref: float, a_ref: float, x_meas: float) -> float:
        u = self._pi(x_ref, v_ref, a_ref, x_meas)
        return u if self.delay is None else self.delay(u)

    def _pi(self, x_ref: float, v_ref: float, a_ref: float, x_meas: float) -> float:
        e = x_ref - x_meas
        u = self.kp * e + self.ki * self.integral
        if self.feedforward:
            v_ff = v_ref + self.lead * a_ref
            u += v_ff / (self.gain_up if v_ff >= 0.0 else self.gain_down)
        u_max = self.u_max
        if -u_max < u < u_max:
            self.integral += e * self.dt
            return u
        if (u > 0.0) != (e > 0.0):  # saturated: integrate only what unwinds it
            self.integral += e * self.dt
        return u_max if u > 0.0 else -u_max


class ReplayController(PositionController):
    """Open loop: the recorded valve command of ``controller.file`` at each tick's time
    (interpolated, held past its ends, saturated at +-u_max), whatever the piston does. Its
    state is the tick it is at (``integral`` stays 0)."""

    def __init__(self, cfg: ControllerConfig, cyl: np.ndarray, dt: float, n_ticks: int) -> None:
        t, u = load_command(cfg.file)
        u_max = float(cyl[hy.U_MAX])
        self.series = np.clip(np.interp(dt * np.arange(n_ticks + 1), t, u), -u_max, u_max).tolist()
        super().__init__(cfg, cyl, dt)

    def reset(self) -> None:
        super().reset()
        self.k = 0

    def state(self) -> tuple:
        return self.k, super().state()

    def set_state(self, state: tuple) -> None:
        self.k, inner = state
        super().set_state(inner)

    def _pi(self, x_ref: float, v_ref: float, a_ref: float, x_meas: float) -> float:
        u = self.series[min(self.k, len(self.series) - 1)]
        self.k += 1
        return u


@dataclass(frozen=True)
class RigInfo:
    """What a plug-in controller is told about the rig when it is built (SI units)."""

    dt: float  # control period, s
    u_max: float  # valve rated input, V (commands beyond it are saturated there)
    valve_gain_up: float  # piston velocity per volt at zero load, extending (m/s per V)
    valve_gain_down: float  # and retracting
    spool_lag_s: float  # the spool's lag 2 zeta_v / omega_v, s
    n_mu: int  # motor units (pressures in Measurement.p_mu and Command.p_mu)
    stroke: float  # m; the piston moves within +-stroke/2


class Controller(Protocol):
    """A plug-in position controller: ``Class(rig: RigInfo, **params)``.

    Each control tick famsim calls :meth:`command` with that tick's :class:`Measurement` and
    holds the answer over the tick: a number (the valve command, V) or a :class:`Command`
    (with MU pressure commands and/or the controller's own x_ref). An optional ``close()`` is
    called when the simulation is done with the controller."""

    def reset(self) -> None:
        """Back to the state of a fresh run (tick 0)."""
        ...

    def command(self, m: Measurement) -> float | Command: ...

    def state(self) -> Any:
        """Everything needed to resume exactly (snapshots; famsim keeps a deep copy)."""
        ...

    def set_state(self, state: Any) -> None: ...


METHODS = ("reset", "command", "state", "set_state")


class PluginController:
    """A plug-in :class:`Controller` as the tick uses it: its answer checked and made a
    :class:`Command`, the valve command saturated at +-u_max, its failures one line naming it
    and the tick."""

    def __init__(self, inner: Any, name: str, u_max: float, n_mu: int, owns_pressure: bool) -> None:
        self.inner, self.name, self.u_max, self.n_mu = inner, name, u_max, n_mu
        self.owns_pressure = owns_pressure

    def reset(self) -> None:
        self._call("reset", None)

    def state(self) -> Any:
        return copy.deepcopy(self._call("state", None))

    def set_state(self, state: Any) -> None:
        self._call("set_state", None, copy.deepcopy(state))

    def report(self) -> None:
        """A plug-in adds nothing to the summary (the external controller reports its link)."""

    def close(self) -> None:
        close = getattr(self.inner, "close", None)
        if callable(close):
            self._call("close", None)

    def command(self, m: Measurement) -> Command:
        out = self._call("command", m, m)
        try:
            cmd = as_command(out)
            u = float(cmd.u)
            p_mu = None if cmd.p_mu is None else tuple(float(p) for p in cmd.p_mu)
            x_ref = None if cmd.x_ref is None else float(cmd.x_ref)
        except (TypeError, ValueError):
            raise self._error(m, f"returned {out!r}: expected a number (V) or a famsim.bridge.Command") from None
        if not all(math.isfinite(v) for v in (u, *(p_mu or ()), *((x_ref,) if x_ref is not None else ()))):
            raise self._error(m, f"returned a non-finite command {cmd}")
        if p_mu is not None and (len(p_mu) != self.n_mu or not self.owns_pressure):
            why = (f"{len(p_mu)} MU pressures for {self.n_mu} MU{'s' * (self.n_mu != 1)}" if self.owns_pressure
                   else "MU pressures, but the task's recruitment sets them")
            raise self._error(m, f"returned {why}")
        return Command(min(max(u, -self.u_max), self.u_max), p_mu, x_ref)  # the amplifier's rated input

    def _call(self, method: str, m: Measurement | None, *args: Any) -> Any:
        try:
            return getattr(self.inner, method)(*args)
        except FamsimError:  # famsim's own kinds of failure say what happened
            raise
        except Exception as exc:  # noqa: BLE001 - the user's code: one line, with where it failed
            frame = traceback.extract_tb(exc.__traceback__)[-1]
            raise self._error(m, f"{method}() raised {type(exc).__name__}: {exc} "
                              f"({frame.filename}:{frame.lineno})") from None

    def _error(self, m: Measurement | None, problem: str) -> PluginError:
        when = f" at t = {m.t:.4f} s (tick {m.tick})" if m is not None else ""
        return PluginError(f"controller {self.name!r}{when}: {problem}")


def rig_info(case: CaseConfig, cyl: np.ndarray, dt: float) -> RigInfo:
    return RigInfo(dt=dt, u_max=float(cyl[hy.U_MAX]), valve_gain_up=hy.valve_velocity(1.0, 0.0, cyl),
                   valve_gain_down=-hy.valve_velocity(-1.0, 0.0, cyl),
                   spool_lag_s=float(2.0 * cyl[hy.ZETA_V] / cyl[hy.OMEGA_V]),
                   n_mu=len(case.bundle.mu_fams or (1,)), stroke=case.cylinder.stroke)


def make_controller(case: CaseConfig, cyl: np.ndarray, dt: float, source: str = "<config>",
                    key: str = "controller.type") -> PositionController | PluginController | ExternalController:
    """The position controller a case names: a built-in one, the external bridge, or a plug-in
    (errors name ``source`` and ``key``). The last two answer a Measurement with a checked
    Command and offer close() and report()."""
    cfg = case.controller
    if cfg.type in ("pi", "pi_ff"):
        return PositionController(cfg, cyl, dt)
    if cfg.type == "replay":
        return ReplayController(cfg, cyl, dt, case.n_ticks)
    rig = rig_info(case, cyl, dt)
    owns_pressure = case.task.type == "none"  # with a task, its recruitment sets the MU pressures
    if cfg.type == "external":
        return ExternalController(case.bridge, dt, rig.u_max, rig.n_mu, owns_pressure)
    call = f"{cfg.type.rpartition(':')[2]}(rig, **params)"
    inner = plugins.build(cfg.type, METHODS, source, key, call, rig, **cfg.params)
    return PluginController(inner, cfg.type, rig.u_max, rig.n_mu, owns_pressure)

