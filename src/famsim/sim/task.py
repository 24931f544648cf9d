"""Joint-angle tracking tasks for a FAM (bundle) on a limb load: angle -> FAM contraction ->
force demand (PID), which a recruitment controller turns into MU pressure commands.

The law itself (:func:`angle_at`, :func:`demand`) is compiled: the Python tick loop calls it
through :class:`JointTask`, the compiled one (:mod:`famsim.sim.compiled`) directly, so the two
cannot drift apart.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from famsim import physics  # noqa: F401 -- numba's cache folder is set before anything compiles
from famsim.config.scene import CaseConfig, TaskConfig


@njit(cache=True)
def angle_at(sine: bool, frequency_hz: float, offset_deg: float, amplitude_deg: float, t: float) -> float:
    """The joint-angle target at t (rad): a sine, or (``sine`` False) a square wave between
    offset and offset + amplitude."""
    phase = 2.0 * math.pi * frequency_hz * t
    if sine:
        wave = math.sin(phase)
    else:
        wave = 1.0 if math.sin(phase) >= 0.0 else 0.0
    return math.radians(offset_deg + amplitude_deg * wave)


def angle_target(cfg: TaskConfig, t: float) -> float:
    """The joint-angle target of a task at t (rad)."""
    return angle_at(cfg.type == "sine", float(cfg.frequency_hz), float(cfg.offset_deg),
                    float(cfg.amplitude_deg), float(t))


class Law(NamedTuple):
    """A task's constants as the compiled :func:`demand` takes them."""

    sine: bool
    frequency_hz: float
    offset_deg: float
    amplitude_deg: float
    angles: np.ndarray  # the joint's range, and the FAM contraction at each angle
    x_of_angle: np.ndarray
    kp: float
    ki: float
    kd: float
    dt: float


@njit(cache=True)
def demand(law: Law, t: float, x: float, v: float, integral: float) -> tuple[float, float]:
    """Bundle force demand (N, >= 0) at time t for contraction x and rate v: PID toward the
    contraction of the target angle; returns it and the integral after the tick."""
    target = np.interp(angle_at(law.sine, law.frequency_hz, law.offset_deg, law.amplitude_deg, t),
                       law.angles, law.x_of_angle)
    e = target - x
    f = law.kp * e + law.ki * integral - law.kd * v
    if f > 0.0 or e > 0.0:  # no wind-up while the FAM cannot push
        integral += e * law.dt
    return max(f, 0.0), integral


class JointTask:
    """PID on the FAM contraction toward the contraction that puts ``joint`` at its target.

    The angle-to-contraction map comes from the limb's own FAM path: it is tabulated once by
    posing the (emulated) limb model over the joint's range.
    """

    def __init__(self, case: CaseConfig, model: mujoco.MjModel, rest: np.ndarray, dt: float) -> None:
        cfg, self.l0 = case.task, case.fam.L0
        j = model.joint(cfg.joint)
        lo, hi = model.jnt_range[j.id] if model.jnt_limited[j.id] else (-math.pi, math.pi)
        angles = np.linspace(lo, hi, 400)
        data = mujoco.MjData(model)
        x = []
        for a in angles:
            data.qpos[:] = rest
            data.qpos[j.qposadr[0]] = a
            mujoco.mj_kinematics(model, data)
            mujoco.mj_tendon(model, data)
            x.append(self.l0 - data.ten_length[model.tendon("fam").id])
        self.law = Law(cfg.type == "sine", float(cfg.frequency_hz), float(cfg.offset_deg),
                       float(cfg.amplitude_deg), angles, np.array(x), float(cfg.kp), float(cfg.ki),
                       float(cfg.kd), float(dt))
        self.qadr = int(j.qposadr[0])
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0

    def demand(self, t: float, x: float, v: float) -> float:
        """Bundle force demand (N, >= 0) at time t for contraction x and rate v."""
        f, self.integral = demand(self.law, t, x, v, self.integral)
        return f
