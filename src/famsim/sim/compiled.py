"""The tick loop of :meth:`Simulation.run` in compiled code, for the built-in loop pieces.

For a mass-spring-damper or a limb load (``load.type: mjcf``), driven by the pressure input or
by a joint-angle task with a built-in recruitment (all, orderly), with the built-in position
controller (pi, pi_ff), the whole run -- load cell (noise, range, tare, Butterworth), the
emulated load (exact-ZOH mass-spring-damper, or the limb's own MuJoCo steps), controller, LVDT,
task and recruitment, the rig's and the twin's MuJoCo steps and the recording -- is one numba
call: MuJoCo's C functions are called through their addresses in the libmujoco that the
``mujoco`` package ships and runs (the one whose callback pointers famsim installs), the MjData
arrays are numpy views handed in once. No Python runs per tick.

Every formula is written in the same order as its Python original (``MassSpringDamper.step``,
``MjcfLoad.step``, ``PositionController.command``, ``LoadCell.read``, ``Butterworth2.__call__``,
the variants' ``pressures``) or is the very function the Python loop calls (the task's
:func:`~famsim.sim.task.demand`, :func:`~famsim.sim.recruitment.orderly`, the limb's
:func:`~famsim.sim.loads.tendon_velocity`), and numba does not reassociate floating point
without fastmath, so both paths give the same bits (tests/test_compiled.py). The function
addresses are arguments, not constants, so numba caches the loop on disk like the physics.
"""

from __future__ import annotations

import ctypes
import functools
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from famsim.errors import FamsimError
from famsim.config.scene import CaseConfig
from famsim.model.rig import RigIndex
from famsim.physics import bundle, fam, hydraulics as hy, kernels_stamp
from famsim.physics.callbacks import KIND_FAM, KIND_FAM_GAS, KIND_FAM_LAG, KIND_FAM_MU
from famsim.records import COLUMNS
from famsim.sim.control import PositionController
from famsim.sim.loads import MassSpringDamper, MjcfLoad, tendon_velocity
from famsim.sim.recruitment import AllTogether, Orderly, fams_upto, orderly, pressure_for
from famsim.sim.sensors import LoadCell, Lvdt
from famsim.sim.task import JointTask, Law, demand

_T, _X_DES, _X_REF, _X_ACT, _F, _P_A, _P_B, _U, _SPOOL, _V_REF = (COLUMNS.index(c) for c in COLUMNS)

# A spool driven by commands within +-u_max stays within ~13 u_max even at valve.damping 0.05
# (resonant bang-bang); beyond 100 u_max its Euler step has diverged, which the saturating valve
# opening would otherwise hide from the piston (measured: a spool at 1e289, the run "fine").
# Both loops (this one and Simulation._check) make this check.
SPOOL_BOUND = 100.0

# What the loop returns in its status: the run ended, or at which check it stopped.
OK, DIVERGED, BEYOND_STROKE, HALTED = 0, 1, 2, 3

# Where the addresses of the C functions sit in the loop's function table.
_FORWARD, _FWD_ACTUATION, _EULER, _STEP, _KINEMATICS, _TENDON, _COM_POS, _FWD_VELOCITY, _CLOCK = range(9)
_MJ_FUNCTIONS = ("mj_forward", "mj_fwdActuation", "mj_Euler", "mj_step", "mj_kinematics", "mj_tendon",
                 "mj_comPos", "mj_fwdVelocity")


def supports(case: CaseConfig) -> bool:
    """Whether the compiled loop runs this case: a built-in load (the exact-ZOH mass-spring-damper
    of :class:`MassSpringDamper` or a limb, :class:`MjcfLoad`), a built-in controller (pi, pi_ff),
    undelayed, under the pressure input or a task with a built-in recruitment (all, orderly);
    plug-ins, external and replayed controllers and a command delay are Python objects, so they
    keep the Python loop, as does an external clevis force (``pressure.input: force``)."""
    return (case.load.type in ("msd", "mjcf") and case.controller.type in ("pi", "pi_ff")
            and case.controller.delay_s == 0.0 and not case.pressure.force_input
            and (case.task.type == "none" or case.bundle.recruitment in ("all", "orderly")))


def shares_twin(case: CaseConfig) -> bool:
    """Whether a compiled run of this case may read its desired twin's run from another's
    (:meth:`CompiledRun.desired`, :mod:`famsim.sim.batch`): a mass-spring-damper under the pressure
    input. A limb's twin is recorded joint by joint and a task's twin recruits on its own state,
    so those step their twin in their own run."""
    return supports(case) and case.load.type == "msd" and case.task.type == "none"


# ----------------------------------------------------------------------------- C calls


@functools.cache
def _library() -> ctypes.CDLL:
    """The libmujoco the bindings run (dlopen of the loaded file returns that same image)."""
    here = Path(mujoco.__file__).parent
    patterns = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
    found = [f for pattern in patterns for f in sorted(here.glob(pattern))]
    if not found:
        raise FamsimError(f"no MuJoCo shared library next to {mujoco.__file__}")
    return ctypes.CDLL(str(found[0]))


@functools.cache
def _functions() -> np.ndarray:
    lib = _library()
    libc = ctypes.CDLL(None)
    names = [getattr(lib, n) for n in _MJ_FUNCTIONS] + [libc.clock_gettime]
    return np.array([ctypes.cast(f, ctypes.c_void_p).value for f in names], dtype=np.int64)


def _callbacks_seen() -> bool:
    """Whether the library the loop calls has famsim's callbacks installed now (inside
    ``callbacks.installed()``): a second copy of libmujoco would run without the FAM physics."""
    return ctypes.c_void_p.in_dll(_library(), "mjcb_act_dyn").value is not None


@intrinsic
def _mj(typingctx, fn, m, d):
    """``fn(m, d)``: a MuJoCo ``void f(const mjModel*, mjData*)`` at address ``fn``."""

    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [vp, vp]).as_pointer())
        builder.call(f, [builder.inttoptr(args[1], vp), builder.inttoptr(args[2], vp)])
        return context.get_dummy_value()

    return types.void(types.int64, types.int64, types.int64), codegen


@intrinsic
def _clock_gettime(typingctx, fn, clock, ts):
    """``clock_gettime(clock, ts)`` at address ``fn``, ``ts`` an int64[2] (struct timespec)."""

    def codegen(context, builder, signature, args):
        i32, vp = ir.IntType(32), ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(i32, [i32, vp]).as_pointer())
        data = context.make_array(signature.args[2])(context, builder, args[2]).data
        builder.call(f, [builder.trunc(args[1], i32), builder.bitcast(data, vp)])
        return context.get_dummy_value()

    return types.void(types.int64, types.int64, ts), codegen


@njit(cache=True)
def _warned(counts) -> bool:
    """Any MuJoCo warning raised in this data (Simulation._check stops on any, too)."""
    for n in counts:
        if n:
            return True
    return False


@njit(cache=True)
def _now(fns, clock, ts):
    _clock_gettime(fns[_CLOCK], clock, ts)
    return ts[0] * 1e9 + ts[1]


# ----------------------------------------------------------------------------- the loop


class Plant(NamedTuple):
    """One MuJoCo model and its data: addresses for the C calls, views of the arrays read."""

    model: int
    data: int
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    act: np.ndarray
    ctrl: np.ndarray
    sensordata: np.ndarray
    ten_length: np.ndarray
    ten_velocity: np.ndarray
    ten_J: np.ndarray
    ten_J_colind: np.ndarray
    warnings: np.ndarray  # mjData.warning[:].number (a strided int32 view)
    fams: np.ndarray  # actuator ids of the bundle's FAMs


def _plant(m: mujoco.MjModel, d: mujoco.MjData, fams: tuple[int, ...] = ()) -> Plant:
    return Plant(m._address, d._address, d.qpos, d.qvel, d.qacc, d.act, d.ctrl, d.sensordata, d.ten_length,
                 d.ten_velocity, d.ten_J, m.ten_J_colind, d.warning.number, np.asarray(fams, dtype=np.int64))


class Loop(NamedTuple):
    """The constants of a run, as the Python objects hold them."""

    n_ticks: int
    substeps: int
    dt: float
    qpos: int  # the rig's piston joint
    force_sensor: int
    force_axis_sign: float
    cylinder: int  # the cylinder actuator
    act_adr: int
    spool: int
    has_chambers: bool
    cell_gain: float  # the load cell's reading per qacc to read Euler's (fast model), else 0
    cyl: np.ndarray  # cylinder parameter vector
    l0: float
    twin_tendon: int
    half_stroke: float
    # load cell and LVDT
    pressure: np.ndarray
    cell_noise: np.ndarray
    lvdt_noise: np.ndarray
    full_scale: float
    tare: float
    has_filter: bool
    b0: float
    b1: float
    b2: float
    a1: float
    a2: float
    # mass-spring-damper
    m: float
    k: float
    c: float
    g: float
    p00: float
    p01: float
    g0: float
    p10: float
    p11: float
    g1: float
    # a limb (MjcfLoad): its steps a tick, its FAM path and Jacobian row, its force actuator
    limb: bool
    limb_n: int
    limb_tendon: int
    limb_j_adr: int
    limb_j_nnz: int
    limb_short_row: bool
    limb_force: int
    # position controller
    kp: float
    ki: float
    ctl_dt: float
    u_max: float
    feedforward: bool
    lead: float
    gain_up: float
    gain_down: float
    # MU pressure trace of a bundle: the first FAM of each MU, its kind, act address, user data
    mu_actuator: np.ndarray
    mu_kind: np.ndarray
    mu_adr: np.ndarray
    mu_user: np.ndarray


class Task(NamedTuple):
    """A joint-angle task and its recruitment, rig and twin alike (``on`` False: the pressure
    input drives the FAMs)."""

    on: bool
    law: Law
    orderly: bool  # else all MUs together
    fams_upto: np.ndarray  # the FAMs of the first k MUs
    prm: np.ndarray
    supply: float
    up: float
    down: float
    fam_mu: np.ndarray  # the MU of each FAM (rig and twin list their FAMs alike)


_NO_LAW = Law(False, 0.0, 0.0, 0.0, np.zeros(2), np.zeros(2), 0.0, 0.0, 0.0, 0.0)

# Indices of the loop's state: the task's and recruitment's in (from reset), everything out.
(S_X, S_V, S_INTEGRAL, S_Z1, S_Z2, S_PRIMED, S_U, S_F, S_TWIN_NS,
 S_TASK, S_TASK_TWIN, S_ACTIVE, S_ACTIVE_TWIN, S_X_DES_PREV) = range(14)
N_STATE = 14


@njit(cache=True, nogil=True)
def _limb_read(c, limb, fns) -> tuple[float, float]:
    """``MjcfLoad._read``: the FAM path's shortening and rate, read fresh after the steps."""
    _mj(fns[_KINEMATICS], limb.model, limb.data)
    _mj(fns[_COM_POS], limb.model, limb.data)
    _mj(fns[_TENDON], limb.model, limb.data)
    if c.limb_short_row:
        v = tendon_velocity(limb.ten_J, c.limb_j_adr, c.limb_j_nnz, limb.ten_J_colind, limb.qvel)
    else:
        _mj(fns[_FWD_VELOCITY], limb.model, limb.data)
        v = limb.ten_velocity[c.limb_tendon]
    return c.l0 - limb.ten_length[c.limb_tendon], -v


@njit(cache=True, nogil=True)
def _recruit(task, t, x, v, eps, integral, active, plant):
    """The task's demand and the recruitment's MU pressures into the plant's FAMs (``_measure``,
    ``_tick_direct``); returns the task's integral and the MUs active after it."""
    f, integral = demand(task.law, t, x, v, integral)
    if task.orderly:
        active, p = orderly(f, eps, task.fams_upto, active, task.prm, task.supply, task.up, task.down)
    else:
        p = pressure_for(f, task.fams_upto[len(task.fams_upto) - 1], eps, task.prm, task.supply)
    for i in range(len(plant.fams)):
        plant.ctrl[plant.fams[i]] = p if task.fam_mu[i] < active else 0.0
    return integral, active


@functools.cache
def _kernel():
    return _loop_kernel(kernels_stamp())


def _loop_kernel(stamp: int):
    """The loop, a closure over the physics kernels' stamp (see :func:`kernels_stamp`)."""

    @njit(cache=True, nogil=True)
    def run(c, task, rig, twin, limb, fns, clock, state, data, mu_pressure, qpos_trace, active_trace, desired,
            twin_stop, halt):
        """Ticks 0..n_ticks from rest as ``Simulation._tick``; returns (status, the tick it stopped
        at, hit end stop) and the end state in ``state`` (which brings the task's start state). A
        non-empty ``desired`` is the twin's x_des of every tick, run before (``twin`` below,
        :meth:`CompiledRun.desired`; ``twin_stop`` the tick its checks stopped it at, -1 for none):
        the twin is then not stepped here (a mass-spring-damper under the pressure input only:
        :func:`shares_twin`). ``halt[0]`` set (by another thread) stops the run after the tick
        under way."""
        stamp  # noqa: B018 -- a closure value, so in the cache key
        shared = len(desired) > 0
        x = v = integral = z1 = z2 = u = f_meas = twin_ns = x_des_prev = 0.0
        task_integral, task_integral_twin = state[S_TASK], state[S_TASK_TWIN]
        active, active_twin = int(state[S_ACTIVE]), int(state[S_ACTIVE_TWIN])
        primed = False
        ts = np.zeros(2, dtype=np.int64)
        status, tick, end_stop = OK, 0, False
        nq = twin.qpos.shape[0]
        for k in range(c.n_ticks + 1):
            # measure: the pressure input (or the task's recruitment) into every FAM, a fresh
            # forward pass, the load cell
            p = c.pressure[k]
            if task.on:
                task_integral, active = _recruit(task, k * c.dt, x, v, rig.qpos[c.qpos] / c.l0, task_integral,
                                                 active, rig)
            else:
                for a in rig.fams:
                    rig.ctrl[a] = p
            _mj(fns[_FORWARD], rig.model, rig.data)
            raw = rig.sensordata[c.force_sensor]
            if c.cell_gain:  # as Simulation._measure
                raw += c.cell_gain * rig.qacc[0]
            f = c.force_axis_sign * raw + c.cell_noise[k]
            fs = c.full_scale
            if f > fs:
                f = fs
            elif f < -fs:
                f = -fs
            f += c.tare
            if c.has_filter:
                if not primed:  # start in steady state at the first sample
                    z1 = f * (1.0 - c.b0)
                    z2 = f * (c.b2 - c.a2)
                    primed = True
                y = c.b0 * f + z1
                z1 = c.b1 * f - c.a1 * y + z2
                z2 = c.b2 * f - c.a2 * y
                f = y
            f_meas = f
            # the twin's FAM shortening, tendon length fresh
            if shared:
                x_des = desired[k]
            else:
                t0 = _now(fns, clock, ts)
                x_des = _twin_x_des(c, twin, fns)
                twin_ns += _now(fns, clock, ts) - t0
            # record the state at t_k
            row = data[k]
            x_act = rig.qpos[c.qpos]
            row[_T] = k * c.dt
            row[_X_DES] = x_des
            row[_X_REF] = x
            row[_X_ACT] = x_act
            row[_F] = f_meas
            if c.has_chambers:
                pa, pb, _, _ = hy.chamber_pressures(x_act, rig.act[c.act_adr + hy.PSI_A],
                                                    rig.act[c.act_adr + hy.PSI_B], c.cyl)
                row[_P_A], row[_P_B] = pa, pb
            else:
                row[_P_A] = row[_P_B] = np.nan
            row[_U] = u
            row[_SPOOL] = rig.act[c.act_adr + c.spool]
            row[_V_REF] = v
            if mu_pressure.shape[1]:  # each MU's pressure, as famsim.model.variants reads it
                for j in range(len(c.mu_actuator)):
                    kind = c.mu_kind[j]
                    eps = x_act / c.mu_user[j][fam.L0]  # each MU's own FAM length
                    if kind == KIND_FAM:
                        mu_pressure[k, j] = rig.ctrl[c.mu_actuator[j]]
                    elif kind == KIND_FAM_LAG:
                        mu_pressure[k, j] = rig.act[c.mu_adr[j]]
                    elif kind == KIND_FAM_MU:
                        mu_pressure[k, j] = bundle.mu_pressure(rig.act[c.mu_adr[j] + bundle.PSI], eps, c.mu_user[j])
                    elif kind == KIND_FAM_GAS:
                        mu_pressure[k, j] = bundle.gas_pressure(rig.act[c.mu_adr[j] + bundle.PSI], eps, c.mu_user[j])
            if qpos_trace.shape[1]:
                qpos_trace[k, :nq] = limb.qpos
                qpos_trace[k, nq:] = twin.qpos
            if active_trace.shape[0]:
                active_trace[k] = active
            tick = k
            if k >= c.n_ticks:
                break
            # actuate: the emulated load under the measured force
            if c.limb:  # its own steps, the FAM pulling along the path
                limb.ctrl[c.limb_force] = -f_meas
                for _ in range(c.limb_n):
                    _mj(fns[_STEP], limb.model, limb.data)
                v_old = v
                x, v = _limb_read(c, limb, fns)
                a_ref = (v - v_old) / c.dt
            else:  # exact ZOH, on its rope
                net = f_meas - c.m * c.g
                x0, v0 = x, v
                x = c.p00 * x0 + c.p01 * v0 + c.g0 * net
                v = c.p10 * x0 + c.p11 * v0 + c.g1 * net
                if x <= 0.0:
                    x = v = a_ref = 0.0
                else:
                    a_ref = (net - c.c * v - c.k * x) / c.m
            # the position controller on the LVDT reading
            e = x - (x_act + c.lvdt_noise[k])
            u = c.kp * e + c.ki * integral
            if c.feedforward:
                v_ff = v + c.lead * a_ref
                u += v_ff / (c.gain_up if v_ff >= 0.0 else c.gain_down)
            if -c.u_max < u < c.u_max:
                integral += e * c.ctl_dt
            else:
                if (u > 0.0) != (e > 0.0):  # saturated: integrate only what unwinds it
                    integral += e * c.ctl_dt
                u = c.u_max if u > 0.0 else -c.u_max
            rig.ctrl[c.cylinder] = u
            _mj(fns[_FWD_ACTUATION], rig.model, rig.data)
            _mj(fns[_EULER], rig.model, rig.data)
            for _ in range(c.substeps - 1):
                _mj(fns[_STEP], rig.model, rig.data)
            row[_U] = u
            # the twin through the same tick (its task on its own state: x_des is still fresh)
            if not shared:
                t0 = _now(fns, clock, ts)
                if task.on:
                    rate = (x_des - x_des_prev) / c.dt
                    task_integral_twin, active_twin = _recruit(task, k * c.dt, x_des, rate, x_des / c.l0,
                                                               task_integral_twin, active_twin, twin)
                    x_des_prev = x_des
                    for _ in range(c.substeps):
                        _mj(fns[_STEP], twin.model, twin.data)
                else:
                    _twin_step(c, twin, fns, p)
                twin_ns += _now(fns, clock, ts) - t0
            tick = k + 1
            # the checks of Simulation._check
            x_act = rig.qpos[c.qpos]
            twin_failed = tick == twin_stop if shared else _twin_failed(twin)
            if (_warned(rig.warnings) or twin_failed or (c.limb and _warned(limb.warnings))
                    or not math.isfinite(x_act) or not math.isfinite(x)
                    or abs(rig.act[c.act_adr + c.spool]) > SPOOL_BOUND * c.u_max):
                status = DIVERGED
                break
            if abs(x_act) > c.half_stroke - 1e-4:
                end_stop = True
            if abs(x) > c.half_stroke:
                status = BEYOND_STROKE
                break
            if halt[0]:
                status = HALTED
                break
        state[S_X], state[S_V], state[S_INTEGRAL] = x, v, integral
        state[S_Z1], state[S_Z2], state[S_PRIMED] = z1, z2, 1.0 if primed else 0.0
        state[S_U], state[S_F], state[S_TWIN_NS] = u, f_meas, twin_ns
        state[S_TASK], state[S_TASK_TWIN], state[S_X_DES_PREV] = task_integral, task_integral_twin, x_des_prev
        state[S_ACTIVE], state[S_ACTIVE_TWIN] = active, active_twin
        return status, tick, end_stop

    @njit(cache=True, nogil=True)
    def twin(c, plant, fns, clock, desired, halt):
        """The twin alone through the ticks of ``run``: its x_des of every tick into ``desired``;
        returns the tick its checks stopped it at (-1: none; -2: halted) and its wall time, ns."""
        stamp  # noqa: B018 -- a closure value, so in the cache key
        ts = np.zeros(2, dtype=np.int64)
        t0 = _now(fns, clock, ts)
        stop = -1
        for k in range(c.n_ticks + 1):
            desired[k] = _twin_x_des(c, plant, fns)
            if k >= c.n_ticks:
                break
            _twin_step(c, plant, fns, c.pressure[k])
            if _twin_failed(plant):
                stop = k + 1
                desired[k + 1:] = np.nan
                break
            if halt[0]:
                stop = -2
                break
        return stop, _now(fns, clock, ts) - t0

    return run, twin


@njit(cache=True)
def _twin_x_des(c, twin, fns) -> float:
    """The twin's FAM shortening, tendon length fresh."""
    _mj(fns[_KINEMATICS], twin.model, twin.data)
    _mj(fns[_TENDON], twin.model, twin.data)
    return c.l0 - twin.ten_length[c.twin_tendon]


@njit(cache=True)
def _twin_step(c, twin, fns, p) -> None:
    """The twin through one tick under the pressure input ``p``."""
    for a in twin.fams:
        twin.ctrl[a] = p
    for _ in range(c.substeps):
        _mj(fns[_STEP], twin.model, twin.data)


@njit(cache=True)
def _twin_failed(twin) -> bool:
    return _warned(twin.warnings) or not math.isfinite(twin.qpos[0])


# ----------------------------------------------------------------------------- the driver


_NO_HALT = np.zeros(1, dtype=np.int8)


@dataclass(frozen=True)
class Desired:
    """The desired twin's run, kept to share between runs with the same twin (famsim.sim.batch):
    x_des of every tick, the tick its checks stopped it at (-1: none), what MuJoCo warned, its
    wall time."""

    x_des: np.ndarray
    stop: int
    wall_s: float
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class Outcome:
    status: int  # OK, DIVERGED, BEYOND_STROKE or HALTED
    tick: int  # the tick the run stopped at (n_ticks when it ran through)
    hit_end_stop: bool
    u: float  # the command held from the last tick
    f_meas: float  # the last load-cell reading
    twin_s: float  # wall time spent on the twin
    x_des_prev: float  # the twin's x_des its task last saw


class CompiledRun:
    """Runs a case's ticks from rest in the compiled loop: the constants are read from the loop's
    Python objects at each run (live changes apply), their end states are written back, so the
    objects end where the Python loop leaves them."""

    def __init__(self, case: CaseConfig, rig_model: mujoco.MjModel, rig: mujoco.MjData, idx: RigIndex,
                 direct_model: mujoco.MjModel, direct: mujoco.MjData, direct_fams: tuple[int, ...],
                 direct_tendon: int, mu_of: list[int], cylinder, cyl: np.ndarray, cell_gain: float,
                 load: MassSpringDamper | MjcfLoad) -> None:
        self.case = case
        self.rig = _plant(rig_model, rig, idx.fams)
        self.twin = _plant(direct_model, direct, direct_fams)
        # A limb steps its own model; else the twin stands in (numba types the argument, the loop
        # does not touch it).
        self.limb = _plant(load.model, load.data) if isinstance(load, MjcfLoad) else self.twin
        self._keep = (rig_model, rig, direct_model, direct, load)  # the owners of the views and addresses
        self.idx, self.direct_tendon, self.cylinder, self.cyl = idx, direct_tendon, cylinder, cyl
        self.cell_gain = cell_gain
        self.fam_mu = np.asarray(mu_of, dtype=np.int64)
        # the first FAM of each MU: the one whose pressure the trace records
        first = [idx.fams[mu_of.index(j)] for j in range(len(case.bundle.mu_fams or (1,)))]
        user = rig_model.actuator_user[first]
        self.mu = (np.asarray(first, dtype=np.int64), user[:, 0].copy(),
                   rig_model.actuator_actadr[first].astype(np.int64), user[:, 1:].copy())

    def _loop(self, load: MassSpringDamper | MjcfLoad, controller: PositionController, cell: LoadCell,
              lvdt: Lvdt, pressure: list[float]) -> Loop:
        case, idx, flt = self.case, self.idx, cell.filter
        b = (flt.b0, flt.b1, flt.b2, flt.a1, flt.a2) if flt is not None else (0.0,) * 5
        if isinstance(load, MassSpringDamper):
            msd = (load.m, load.k, load.c, load.g,
                   load._p00, load._p01, load._g0, load._p10, load._p11, load._g1)
            limb = (False, 0, 0, 0, 0, True, 0)
        else:
            msd = (0.0,) * 10
            limb = (True, load.n, load.t, load.j_adr, load.j_nnz, load.short_row, load.a)
        ctl = (controller.kp, controller.ki, controller.dt, controller.u_max)
        return Loop(case.n_ticks, case.substeps, 1.0 / case.controller.rate_hz, idx.qpos, idx.force_sensor,
                    idx.force_axis_sign, idx.cylinder, idx.act_adr, self.cylinder.spool,
                    self.cylinder.has_chambers, self.cell_gain, self.cyl, float(case.fam.L0),
                    self.direct_tendon,
                    0.5 * case.cylinder.stroke, np.asarray(pressure, dtype=np.float64),
                    np.asarray(cell.noise, dtype=np.float64), np.asarray(lvdt.noise, dtype=np.float64),
                    float(cell.full_scale), float(cell.tare), flt is not None, *map(float, b),
                    *map(float, msd), *limb, *map(float, ctl), controller.feedforward, float(controller.lead),
                    float(controller.gain_up), float(controller.gain_down), *self.mu)

    def desired(self, load: MassSpringDamper, controller: PositionController, cell: LoadCell, lvdt: Lvdt,
                pressure: list[float], halt: np.ndarray | None = None) -> Desired | None:
        """The twin alone from rest (after ``Simulation.reset``, callbacks installed); None when
        ``halt`` stopped it."""
        if not _callbacks_seen():
            raise FamsimError("the compiled loop's libmujoco has no famsim callbacks installed")
        x_des = np.empty(self.case.n_ticks + 1)
        stop, ns = _kernel()[1](self._loop(load, controller, cell, lvdt, pressure), self.twin, _functions(),
                                time.CLOCK_MONOTONIC, x_des, _NO_HALT if halt is None else halt)
        if stop == -2:
            return None
        x_des.flags.writeable = False
        return Desired(x_des, int(stop), 1e-9 * float(ns))

    def _task(self, task: JointTask | None, recruit) -> Task:
        if task is None:
            return Task(False, _NO_LAW, False, np.zeros(2, dtype=np.int64), np.zeros(1), 0.0, 0.0, 0.0,
                        self.fam_mu)
        assert isinstance(recruit, (AllTogether, Orderly))  # supports() let no plug-in through
        up, down = (recruit.up, recruit.down) if isinstance(recruit, Orderly) else (0.0, 0.0)
        return Task(True, task.law, isinstance(recruit, Orderly), fams_upto(recruit.mu_fams),
                    np.asarray(recruit.prm, dtype=np.float64), float(recruit.supply), float(up), float(down),
                    self.fam_mu)

    def run(self, load: MassSpringDamper | MjcfLoad, controller: PositionController, cell: LoadCell,
            lvdt: Lvdt, pressure: list[float], data: np.ndarray, trace, tasks: tuple | None = None,
            desired: Desired | None = None, halt: np.ndarray | None = None) -> Outcome:
        """All ticks from rest (after ``Simulation.reset``, callbacks installed); fills ``data``
        and the ``trace`` (limb joint positions, MU pressures, active MUs) up to the tick the run
        stopped at. ``tasks``: (task, the twin's task, recruitment, the twin's recruitment), at
        their start state; they end where the Python loop leaves them. With ``desired`` (the same
        case's twin, :meth:`desired`) the twin is read from it instead of stepped. ``halt``: a
        one-element int8 array that stops the run (status HALTED) when another thread sets it."""
        if not _callbacks_seen():
            raise FamsimError("the compiled loop's libmujoco has no famsim callbacks installed")
        task, task_twin, recruit, recruit_twin = tasks if tasks is not None else (None,) * 4
        state = np.zeros(N_STATE)
        if task is not None:
            state[S_TASK], state[S_TASK_TWIN] = task.integral, task_twin.integral
            state[S_ACTIVE], state[S_ACTIVE_TWIN] = recruit.active, recruit_twin.active

        def view(a, shape):
            return a if a is not None else np.empty(shape)

        n = len(data)
        given, stop = (desired.x_des, desired.stop) if desired is not None else (np.empty(0), -1)
        status, tick, end_stop = _kernel()[0](
            self._loop(load, controller, cell, lvdt, pressure), self._task(task, recruit),
            self.rig, self.twin, self.limb, _functions(), time.CLOCK_MONOTONIC, state, data,
            view(trace.mu_pressure, (n, 0)), view(trace.qpos, (n, 0)), view(trace.active, (0,)),
            given, stop, _NO_HALT if halt is None else halt)
        load.x, load.v = float(state[S_X]), float(state[S_V])
        controller.integral = float(state[S_INTEGRAL])
        if cell.filter is not None:
            cell.filter.z1, cell.filter.z2, cell.filter._primed = (float(state[S_Z1]), float(state[S_Z2]),
                                                                   bool(state[S_PRIMED]))
        if task is not None:
            task.integral, task_twin.integral = float(state[S_TASK]), float(state[S_TASK_TWIN])
            recruit.active, recruit_twin.active = int(state[S_ACTIVE]), int(state[S_ACTIVE_TWIN])
        twin_s = desired.wall_s if desired is not None else 1e-9 * float(state[S_TWIN_NS])
        return Outcome(int(status), int(tick), bool(end_stop), float(state[S_U]), float(state[S_F]), twin_s,
                       float(state[S_X_DES_PREV]))
