"""Emulated loads: what the admittance controller integrates under the measured FAM force.

A load advances one control tick under the force held over that tick (zero-order hold, as the
real controller sees it) and returns its displacement, velocity and acceleration along the FAM
line (x up = FAM contraction).

A plug-in load (``load.type: module:Class`` or ``file.py:Class``) is any class of the
:class:`Load` protocol, built as ``Class(dt=..., gravity=..., **load.params)``. Its desired
(direct-coupled) twin is a second instance of the same class, built with ``dt`` = the physics
step and stepped once a physics step under the FAM's own force, read from a FAM-only MuJoCo model
whose slide follows the twin load (:class:`PluginTwin`): the load law meets the FAM directly,
with no cylinder and no control tick in between.
"""

from __future__ import annotations

import copy
import math
import traceback
from typing import Any, Protocol

import mujoco
import numpy as np
from numba import njit

from famsim.config.scene import CaseConfig
from famsim.errors import PluginError
from famsim.model.build import is_limb
from famsim.model.limbs import TENDON, limb_spec, rest_qpos
from famsim.config import plugins


class Load(Protocol):
    """An emulated load. A plug-in: ``Class(dt, gravity, **params)``, one degree of freedom
    along the FAM line as far as famsim sees it (x, + = FAM contraction, 0 = the FAM at rest
    length L0). ``reset()`` puts it at rest at x = 0; below x = 0 the FAM would stretch past L0,
    so a load that hangs on the FAM rests there (as the built-in mass-spring-damper does)."""

    x: float  # displacement along the FAM line now (m, + = FAM contraction)

    def reset(self) -> None: ...

    def step(self, force: float) -> tuple[float, float, float]:
        """Advance ``dt`` under ``force`` (N, FAM tension, held); return (x, v, a) at its end."""
        ...

    def state(self) -> object:
        """Everything needed to resume exactly (for snapshots; famsim keeps a deep copy)."""
        ...

    def set_state(self, state: object) -> None: ...


METHODS = ("reset", "step", "state", "set_state")


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small dense matrices)."""
    norm = np.abs(a).sum(axis=1).max()
    squarings = max(0, int(np.ceil(np.log2(norm / 0.25))) if norm > 0.25 else 0)
    a = a / 2.0**squarings
    term = np.eye(len(a))
    out = term.copy()
    for n in range(1, 20):
        term = term @ a / n
        out += term
    for _ in range(squarings):
        out = out @ out
    return out


class MassSpringDamper:
    """Eq. 12, m x'' + c x' + k x = F - m g, on a rope: x >= 0 (docs/model.md §1, 3).

    The tick is integrated exactly for the held force (matrix exponential of the linear ODE), so
    the only discretization error of the emulated load is the hold itself.
    """

    def __init__(self, m: float, k: float, c: float, g: float, dt: float) -> None:
        self.m, self.k, self.c, self.g = m, k, c, g
        a = np.zeros((3, 3))
        a[0, 1] = 1.0
        a[1, 0], a[1, 1], a[1, 2] = -k / m, -c / m, 1.0 / m
        e = expm(a * dt)
        # Plain floats: this runs every tick, and numpy scalars are slow in Python arithmetic.
        self._p00, self._p01, self._g0 = (float(v) for v in e[0])
        self._p10, self._p11, self._g1 = (float(v) for v in e[1])
        self.reset()

    def reset(self) -> None:
        self.x = 0.0
        self.v = 0.0

    def state(self) -> tuple[float, float]:
        return self.x, self.v

    def set_state(self, state: tuple[float, float]) -> None:
        self.x, self.v = state

    def step(self, force: float) -> tuple[float, float, float]:
        net = force - self.m * self.g
        x0, v0 = self.x, self.v
        x = self._p00 * x0 + self._p01 * v0 + self._g0 * net
        v = self._p10 * x0 + self._p11 * v0 + self._g1 * net
        if x <= 0.0:  # the rope holds the load at its rest length
            self.x = self.v = 0.0
            return 0.0, 0.0, 0.0
        self.x, self.v = x, v
        return x, v, (net - self.c * v - self.k * x) / self.m


# MuJoCo sums a sparse row of four or more entries in four partial sums (mju_dotSparse); below
# four it adds them in order, as :func:`tendon_velocity` does.
SHORT_ROW = 4


@njit(cache=True)
def tendon_velocity(ten_j: np.ndarray, adr: int, nnz: int, colind: np.ndarray, qvel: np.ndarray) -> float:
    """A tendon's velocity, its sparse Jacobian row (from ``mj_tendon``) times qvel, summed in
    the order of ``mj_fwdVelocity`` for rows shorter than :data:`SHORT_ROW` (the same bits)."""
    v = 0.0
    for i in range(adr, adr + nnz):
        v += ten_j[i] * qvel[colind[i]]
    return v


class MjcfLoad:
    """An emulated limb: its own MjModel stepped through each control tick under the measured
    FAM force applied along the FAM path; returns the path's shortening, rate and acceleration.

    The path is read fresh after the steps (``mj_step`` leaves tendon length and velocity one
    step old) by the position stages it needs -- kinematics, com, tendon -- and J qvel, not a
    whole ``mj_forward`` (no constraint solve); a row of :data:`SHORT_ROW` or more entries takes
    ``mj_fwdVelocity``. The next ``mj_step`` recomputes everything, so the trajectory is that of
    a full forward pass (tests/test_compiled.py)."""

    def __init__(self, case: CaseConfig, dt: float) -> None:
        self.model = limb_spec(case, "emulated").compile()
        self.data = mujoco.MjData(self.model)
        self.l0, self.dt = case.fam.L0, dt
        self.t = self.model.tendon(TENDON).id
        self.a = self.model.actuator("load_force").id
        self.n = round(dt / self.model.opt.timestep)
        self.j_adr, self.j_nnz = int(self.model.ten_J_rowadr[self.t]), int(self.model.ten_J_rownnz[self.t])
        self.short_row = self.j_nnz < SHORT_ROW
        self.rest = rest_qpos(self.model, case.load.rest_key, str(case.load.file))
        self.reset()

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.rest
        mujoco.mj_forward(self.model, self.data)
        self.x = self.v = 0.0

    def _read(self) -> tuple[float, float]:
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)  # the Jacobian's reference points
        mujoco.mj_tendon(m, d)
        if self.short_row:
            v = tendon_velocity(d.ten_J, self.j_adr, self.j_nnz, m.ten_J_colind, d.qvel)
        else:
            mujoco.mj_fwdVelocity(m, d)
            v = float(d.ten_velocity[self.t])
        return self.l0 - float(d.ten_length[self.t]), -v

    def step(self, force: float) -> tuple[float, float, float]:
        self.data.ctrl[self.a] = -force  # the FAM pulls: a negative tendon force
        mujoco.mj_step(self.model, self.data, self.n)
        v_old = self.v
        self.x, self.v = self._read()
        return self.x, self.v, (self.v - v_old) / self.dt

    def state(self):
        out = np.empty(mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION))
        mujoco.mj_getState(self.model, self.data, out, mujoco.mjtState.mjSTATE_INTEGRATION)
        return out, self.x, self.v

    def set_state(self, state) -> None:
        arr, self.x, self.v = state
        mujoco.mj_setState(self.model, self.data, arr, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)


class PluginLoad:
    """A plug-in :class:`Load` as the tick uses it: x and v kept from its answers, its state
    deep-copied, its failures one line naming it and the force."""

    def __init__(self, inner: Any, name: str) -> None:
        self.inner, self.name = inner, name
        self.x = self.v = 0.0

    def reset(self) -> None:
        self._call("reset")
        self.x = self.v = 0.0

    def step(self, force: float) -> tuple[float, float, float]:
        out = self._call("step", force)
        try:
            x, v, a = (float(q) for q in out)
        except (TypeError, ValueError):
            raise PluginError(f"load {self.name!r}: step({force:g}) returned {out!r}; expected (x, v, a)") from None
        if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(a)):
            raise PluginError(f"load {self.name!r}: step({force:g}) returned {(x, v, a)}: not finite")
        self.x, self.v = x, v
        return x, v, a

    def state(self) -> tuple[Any, float, float]:
        return copy.deepcopy(self._call("state")), self.x, self.v

    def set_state(self, state: tuple[Any, float, float]) -> None:
        inner, self.x, self.v = state
        self._call("set_state", copy.deepcopy(inner))

    def _call(self, method: str, *args: Any) -> Any:
        try:
            return getattr(self.inner, method)(*args)
        except Exception as exc:  # noqa: BLE001 - the user's code: one line, with where it failed
            frame = traceback.extract_tb(exc.__traceback__)[-1]
            raise PluginError(f"load {self.name!r}: {method}() raised {type(exc).__name__}: {exc} "
                              f"({frame.filename}:{frame.lineno})") from None


def plugin_load(case: CaseConfig, dt: float, source: str = "<config>", key: str = "load.type") -> PluginLoad:
    """The case's plug-in load class, built for a step of ``dt``."""
    cls = case.load.type.rpartition(":")[2]
    inner = plugins.build(case.load.type, METHODS, source, key, f"{cls}(dt={dt:g}, gravity, **params)",
                          dt=dt, gravity=case.sim.gravity, **case.load.params)
    return PluginLoad(inner, case.load.type)


def emulated_load(case: CaseConfig, dt: float) -> Load:
    """The load the admittance controller integrates: the case's limb, its mass-spring-damper
    or its plug-in."""
    if is_limb(case):
        return MjcfLoad(case, dt)
    if case.load.type != "msd":
        return plugin_load(case, dt, key=f"{case.name}.load.type")
    return MassSpringDamper(case.load.m, case.load.k, case.load.c, case.sim.gravity, dt)


class PluginTwin:
    """The desired system of a plug-in load: a copy of the load, built for the physics step h,
    stepped each h under the FAM force of the direct model (``msd_direct.xml``, its slide put at
    the load's x and v before each step: the FAM's pressure states integrate there, the slide's
    own dynamics are not used). After :meth:`step` the slide holds the load's state, so the
    twin's FAM length reads x_des as for any load."""

    def __init__(self, case: CaseConfig, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.load = plugin_load(case, model.opt.timestep, key=f"{case.name}.load.type")
        self.model, self.data = model, data
        self.dof = model.joint("x").dofadr[0]

    def reset(self) -> None:
        self.load.reset()

    def step(self, n: int) -> None:
        m, d, i = self.model, self.data, self.dof
        for _ in range(n):
            d.qpos[i], d.qvel[i] = self.load.x, self.load.v
            mujoco.mj_step(m, d)  # the FAM force at the load's state, then the MU states over h
            self.load.step(float(d.qfrc_actuator[i]))  # the FAM's pull along +x
        d.qpos[i], d.qvel[i] = self.load.x, self.load.v

    def state(self) -> tuple:
        return self.load.state()

    def set_state(self, state: tuple) -> None:
        self.load.set_state(state)
