"""The simulation object: rig + callbacks + admittance controller + emulated load + desired twin.

One control tick (zero-order hold at the controller rate):
  1. read the load cell and the LVDT of the rig (noise, range, tare, filter);
  2. advance the emulated load under the measured force -> x_ref, v_ref, a_ref;
  3. position controller -> valve command (a built-in one, or a plug-in / external one that sees
     the whole :class:`~famsim.bridge.Measurement`); FAM pressure from the input profile;
  4. step the rig and the direct-coupled twin (same FAM, same load, no cylinder) through the
     tick with MuJoCo (famsim's callbacks supply the FAM and cylinder physics).

The viewer, the batch runner and sweeps all drive this object through the one tick loop
(:meth:`Simulation.step`, :meth:`Simulation.run`); nothing downstream integrates physics. For the
built-in loads, controllers and recruitments :meth:`Simulation.run` runs the same loop compiled
(:mod:`famsim.sim.compiled`, the same bits, no Python per tick).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from famsim.bridge import Measurement
from famsim.config.scene import CaseConfig, ControllerConfig, PressureConfig, is_plugin
from famsim.errors import DivergenceError, FamsimError
from famsim.model.build import build_direct, build_rig, direct_rest, is_limb
from famsim.model.limbs import qpos_names
from famsim.model.checks import check_case
from famsim.model.actuators import mu_of_fams
from famsim.model.parameters import cylinder_vector, fam_vector
from famsim.model.rig import RigIndex
from famsim.model.variants import cylinder_variant, mu_variant
from famsim.physics import callbacks
from famsim.records import COLUMNS, Record
from famsim.sim import compiled as compiled_loop, recruitment
from famsim.sim.control import PositionController, make_controller
from famsim.sim.inputs import force_at, force_ticks, pressure_at
from famsim.sim.loads import Load, PluginTwin, emulated_load, plugin_load
from famsim.sim.sensors import LoadCell, Lvdt, load_cell_tare
from famsim.sim.task import JointTask

_T, _X_DES, _X_REF, _X_ACT, _F, _P_A, _P_B, _U, _SPOOL, _V_REF = (COLUMNS.index(c) for c in COLUMNS)


class Halted(Exception):
    """A compiled run stopped from another thread through :attr:`Simulation.halt` (a batch being
    interrupted): no result."""


@dataclass(frozen=True)
class Snapshot:
    """Everything needed to resume a run exactly: MuJoCo states (act holds the chamber psi and
    the spool) and the controller-side states."""

    tick: int
    rig: np.ndarray
    direct: np.ndarray
    load: object
    controller: object  # the controller's state() (the PI's integral)
    filter: tuple[float, float, bool] | None
    task: tuple | None = None  # task integrals, recruitment controllers (copies), twin's last x
    u: float = 0.0  # the valve command held from the last tick
    twin: object = None  # a plug-in load's twin copy
    p_cmd: tuple[float, ...] | None = None  # the controller's MU pressure commands in force
    x_ref_cmd: float | None = None  # the x_ref the controller reported


_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_MJ_TIME = re.compile(r"\s*Time = \S+$")  # MuJoCo's own clock in its warnings: one model's, not the run's


def _state(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    out = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, out, _STATE)
    return out


class Simulation:
    """``compiled``: whether :meth:`run` may use the compiled tick loop where the case allows it
    (:func:`famsim.sim.compiled.supports`); False keeps the Python loop (same bits, slower)."""

    def __init__(self, case: CaseConfig, compiled: bool = True) -> None:
        check_case(case, key=case.name)
        self.case = case
        self.dt = 1.0 / case.controller.rate_hz
        self.substeps = case.substeps
        self.n_ticks = case.n_ticks
        self.cylinder = cylinder_variant(case.cylinder)
        self.mu = mu_variant(case.bundle)
        self.limb = is_limb(case)
        self.rig_model = build_rig(case)
        self.direct_model = build_direct(case)
        self.rig = mujoco.MjData(self.rig_model)
        self.direct = mujoco.MjData(self.direct_model)
        self.idx = RigIndex.of(self.rig_model)
        # Views into MjData, looked up once: the tick loop is Python and runs 10^3 times per s.
        self._ctrl, self._qpos, self._sensordata = self.rig.ctrl, self.rig.qpos, self.rig.sensordata
        self.cyl = cylinder_vector(case)
        self._cell_gain = self._load_cell_gain()
        self.load: Load = emulated_load(case, self.dt)
        self._direct_rest = direct_rest(case, self.direct_model)
        self._direct_fams = RigIndex.of_fams(self.direct_model)
        self._direct_tendon = self.direct_model.tendon("fam").id
        self._mu_of = mu_of_fams(case)
        self.n_mu = len(case.bundle.mu_fams or (1,))
        self.task = self.task_direct = None
        self.recruit = self.recruit_direct = None
        if case.task.type != "none":  # the FAM (bundle) tracks a joint angle: closed-loop pressure
            self.task = JointTask(case, self.load.model, self.load.rest, self.dt)
            self.task_direct = JointTask(case, self.load.model, self.load.rest, self.dt)
        # A plug-in load's desired twin: a copy of it under the FAM of the direct model.
        self.twin = PluginTwin(case, self.direct_model, self.direct) if is_plugin(case.load.type) else None
        s = case.sensors
        rng = np.random.default_rng(s.seed)
        n = self.n_ticks + 1
        self.load_cell = LoadCell(s.load_cell_noise, s.load_cell_full_scale, load_cell_tare(case),
                                  s.filter_hz, self.dt, rng, n)
        self.lvdt = Lvdt(s.lvdt_noise, rng, n)
        # The pressure input at every tick (the tick loop reads one a tick, with ``item``).
        self.pressure = np.array([pressure_at(case.pressure, k * self.dt) for k in range(n)])
        # ``pressure.input: force``: F_e per tick, up on the rig's clevis and the twin's mass
        # (xfrc_applied: no model element, so no MJCF default can reach it); the load cell reads it
        self.force = None
        if case.pressure.force_input:
            self.force = force_ticks(case.pressure, self.dt, n)
            self._clevis, self._mass = self.rig_model.body("clevis").id, self.direct_model.body("mass").id
        # Last: an external controller binds its port here (close() releases it).
        self.controller = make_controller(case, self.cyl, self.dt, key=f"{case.name}.controller.type")
        self._builtin = isinstance(self.controller, PositionController)
        self.tick = 0
        self.hit_end_stop = False
        self._u = self._f_meas = self._x_des_prev = self._twin_wall = 0.0
        self._compiled = None
        self.halt: np.ndarray | None = None  # a one-element int8 array another thread may set: Halted
        if compiled and compiled_loop.supports(case):
            self._compiled = compiled_loop.CompiledRun(
                case, self.rig_model, self.rig, self.idx, self.direct_model, self.direct, self._direct_fams,
                self._direct_tendon, self._mu_of, self.cylinder, self.cyl, self._cell_gain, self.load)
        self.reset()

    def _load_cell_gain(self) -> float:
        """What the load cell's raw reading gains per m/s^2 of mj_forward's acceleration to read
        the acceleration Euler applies, when the cylinder's damper is the joint's (fast model);
        else 0.

        MuJoCo's sensors see the explicit acceleration of mj_forward, but Euler integrates the
        joint damping implicitly: (M + h B) qacc_Euler = M qacc. With a stiff damper the two differ
        by far (1 : 68 at 1 ms with the default fast_kv), and the load cell, which carries the
        clevis's inertia, would read an acceleration the step never applies. The rig has one dof
        (a slide), so the ratio r = M / (M + h B) is a constant, and the reading is affine in qacc
        with a constant slope S, measured here with MuJoCo's own sensor pass: the reading at
        qacc_Euler is the reading + S (r - 1) qacc."""
        if not self.cylinder.joint_damping(self.cyl):
            return 0.0
        m, d = self.rig_model, mujoco.MjData(self.rig_model)
        mujoco.mj_fwdPosition(m, d)
        mass = float(d.M[m.dof_Madr[0]])
        ratio = mass / (mass + m.opt.timestep * float(m.dof_damping[0]))
        reading = []
        for qacc in (0.0, 1.0):
            d.qacc[0] = qacc
            mujoco.mj_rnePostConstraint(m, d)
            mujoco.mj_sensorAcc(m, d)
            reading.append(float(d.sensordata[self.idx.force_sensor]))
        return (reading[1] - reading[0]) * (ratio - 1.0)

    # ------------------------------------------------------------------ state

    def reset(self) -> None:
        """Rest state at t = 0: piston at mid-stroke held by the oil, FAM unpressurized and taut
        at L0, emulated and twin loads on the rope."""
        m, d, i = self.rig_model, self.rig, self.idx
        callbacks.mujoco_warnings().clear()  # a fresh run: an abandoned one's warnings are not its
        mujoco.mj_resetData(m, d)
        mujoco.mj_resetData(self.direct_model, self.direct)
        self.direct.qpos[:] = self._direct_rest
        weight = -self.case.cylinder.moving_mass * self.case.sim.gravity
        d.act[i.act_adr:i.act_adr + self.cylinder.actdim] = self.cylinder.rest_act(self.cyl, weight)
        self.load.reset()
        if self.twin is not None:
            self.twin.reset()
        self.controller.reset()
        # A plug-in's MU pressure commands in force (None: the scene's input) and next; its x_ref.
        self._p_cmd = self._p_next = self._x_ref_cmd = None
        if self.task is not None:
            b = self.case.bundle
            mus, prm = list(b.mu_fams or (1,)), fam_vector(self.case)
            self.recruit = recruitment.make(b.recruitment, mus, prm, b.supply_pressure)
            self.recruit_direct = recruitment.make(b.recruitment, mus, prm, b.supply_pressure)
            self.task.reset()
            self.task_direct.reset()
        self.load_cell.reset()
        self.tick = 0
        with callbacks.installed():
            mujoco.mj_forward(m, d)
            mujoco.mj_forward(self.direct_model, self.direct)
        self._u = self._f_meas = self._x_des_prev = self._twin_wall = 0.0
        self.hit_end_stop = False

    def snapshot(self) -> Snapshot:
        f = self.load_cell.filter
        task = None
        if self.task is not None:
            task = (self.task.integral, self.task_direct.integral, copy.deepcopy(self.recruit),
                    copy.deepcopy(self.recruit_direct), self._x_des_prev)
        return Snapshot(self.tick, _state(self.rig_model, self.rig), _state(self.direct_model, self.direct),
                        self.load.state(), self.controller.state(),
                        (f.z1, f.z2, f._primed) if f else None, task, self._u,
                        None if self.twin is None else self.twin.state(), self._p_cmd, self._x_ref_cmd)

    def restore(self, snap: Snapshot) -> None:
        mujoco.mj_setState(self.rig_model, self.rig, snap.rig, _STATE)
        mujoco.mj_setState(self.direct_model, self.direct, snap.direct, _STATE)
        self.tick = snap.tick
        self._u = snap.u
        self.load.set_state(snap.load)
        self.controller.set_state(snap.controller)
        if self.twin is not None:
            self.twin.set_state(snap.twin)
        self._p_cmd = self._p_next = snap.p_cmd
        self._x_ref_cmd = snap.x_ref_cmd
        if snap.filter is not None:
            f = self.load_cell.filter
            f.z1, f.z2, f._primed = snap.filter
        if snap.task is not None:
            self.task.integral, self.task_direct.integral, recruit, recruit_direct, self._x_des_prev = snap.task
            self.recruit, self.recruit_direct = copy.deepcopy(recruit), copy.deepcopy(recruit_direct)
        with callbacks.installed():
            mujoco.mj_forward(self.rig_model, self.rig)
            mujoco.mj_forward(self.direct_model, self.direct)

    # ------------------------------------------------------------------ live changes

    def set_pressure(self, cfg: PressureConfig) -> None:
        """Change the FAM pressure input (and a force input's excitation) from the present tick on
        (the viewer's live knob). The kind of input stays the one the simulation was built with."""
        if cfg.force_input != self.case.pressure.force_input:
            raise FamsimError("pressure.input: cannot change while a simulation runs (it sets where "
                              "the excitation acts); start a new one")
        self.case = dataclasses.replace(self.case, pressure=cfg)
        for k in range(self.tick, len(self.pressure)):
            self.pressure[k] = pressure_at(cfg, k * self.dt)
            if self.force is not None:
                self.force[k] = force_at(cfg, k * self.dt)

    def set_controller(self, cfg: ControllerConfig) -> None:
        """Change the position controller's type or gains now. From built-in to built-in the
        integral state carries over; a plug-in or external one is rebuilt (the old one closed)
        only when its type or params change: kp and ki are the built-ins' gains."""
        old, self.case = self.case.controller, dataclasses.replace(self.case, controller=cfg)
        if not self._builtin:
            if (cfg.type, cfg.params) == (old.type, old.params):
                return
            self.controller.close()  # first: an external one frees its port for the next
        new = make_controller(self.case, self.cyl, self.dt, key=f"{self.case.name}.controller.type")
        if self._builtin and isinstance(new, PositionController):
            new.integral = self.controller.integral
        self.controller, self._builtin = new, isinstance(new, PositionController)

    def close(self) -> None:
        """Done with this simulation: a plug-in or external controller lets go of what it holds
        (the bridge tells its controller the run is over and frees the port)."""
        if not self._builtin:
            self.controller.close()

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *_) -> None:
        self.close()

    # ------------------------------------------------------------------ readouts

    @property
    def time(self) -> float:
        return self.tick * self.dt

    @property
    def finished(self) -> bool:
        return self.tick >= self.n_ticks

    def pressures(self) -> tuple[float, float]:
        """Chamber pressures (P_A, P_B) now; NaN for the reduced-order cylinder."""
        adr = self.idx.act_adr
        return self.cylinder.pressures(self._qpos[self.idx.qpos], self.rig.act[adr:adr + self.cylinder.actdim],
                                       self.cyl)

    def spool(self) -> float:
        return float(self.rig.act[self.idx.act_adr + self.cylinder.spool])

    def mu_pressures(self) -> list[float]:
        """Each MU's pressure in the rig now (its command for instant MUs)."""
        m, d, i = self.rig_model, self.rig, self.idx
        x = d.qpos[i.qpos]
        return [self.mu.pressure(m, d, i.fams[self._mu_of.index(j)], x) for j in range(self.n_mu)]

    def energy(self) -> dict | None:
        """Energy drawn and delivered by each MU of the rig's bundle so far (hydraulic and pneumatic
        MUs), J: see :meth:`famsim.model.variants.HydraulicMu.energy`; None for other MUs."""
        if not self.mu.has_energy:
            return None
        return self.mu.energy(self.rig_model, self.rig, self.idx.fams, self._mu_of, self.n_mu,
                              float(self.rig.qpos[self.idx.qpos]))

    def x_des(self) -> float:
        """The desired response now: the twin's FAM shortening from L0 (tendon length fresh,
        not the one mj_step computed before its last integration)."""
        m, d = self.direct_model, self.direct
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        return self.case.fam.L0 - float(d.ten_length[self._direct_tendon])

    def limb_qpos(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Joint positions of the emulated limb and of the direct-coupled one (limb loads)."""
        if not self.limb:
            return None
        return self.load.data.qpos.copy(), self.direct.qpos.copy()

    def sample(self) -> tuple[float, ...]:
        """The row of :data:`COLUMNS` at the last measurement."""
        row = np.empty(len(COLUMNS))
        self._write(row, self.x_des())
        return tuple(float(v) for v in row)

    # ------------------------------------------------------------------ stepping
    #
    # A tick k is measure (state at t_k) then actuate (command held over [t_k, t_k+1)):
    #   measure: FAM pressure p(t_k) into ctrl, mj_forward -> the load-cell force sensor at t_k;
    #   actuate: emulated load and position controller -> valve command; mj_fwdActuation to
    #            redo the spool rate with the new command (no force depends on it), mj_Euler,
    #            then the remaining substeps.
    # Reading the sensor after a plain mj_step would see the state one step old (MuJoCo
    # computes sensors before integrating); that O(h) delay is negative damping against the
    # stiff FAM and spoils time-step convergence (measured: 0.28 % of the peak between h and
    # h/2, against 0.03 % when read fresh). This order reads it fresh at no extra forward pass.

    def _measure(self) -> None:
        i = self.idx
        if self._p_cmd is not None:  # a plug-in controller commands the MU pressures
            for a, mu in zip(i.fams, self._mu_of, strict=True):
                self._ctrl[a] = self._p_cmd[mu]
        elif self.task is None:
            p = self.pressure.item(self.tick)
            for a in i.fams:  # every MU follows the pressure input together
                self._ctrl[a] = p
        else:  # the task's force demand, shared out among the MUs by the recruitment controller
            f = self.task.demand(self.tick * self.dt, self.load.x, self.load.v)
            cmds = self.recruit.commands(f, self._qpos[i.qpos] / self.case.fam.L0)
            for a, mu in zip(i.fams, self._mu_of, strict=True):
                self._ctrl[a] = cmds[mu]
        if self.force is not None:
            self.rig.xfrc_applied[self._clevis, 2] = self.force.item(self.tick)
        mujoco.mj_forward(self.rig_model, self.rig)
        raw = self._sensordata[i.force_sensor]
        if self._cell_gain:  # the load cell sees the acceleration Euler applies
            raw += self._cell_gain * self.rig.qacc[0]
        self._f_meas = self.load_cell.read(self.tick, i.force_axis_sign * raw)

    def _actuate(self) -> None:
        i, d, m = self.idx, self.rig, self.rig_model
        x_ref, v_ref, a_ref = self.load.step(self._f_meas)
        x_meas = self.lvdt.read(self.tick, self._qpos[i.qpos])
        if self._builtin:
            u = self.controller.command(x_ref, v_ref, a_ref, x_meas)
        else:
            u = self._command(x_ref, v_ref, a_ref, x_meas)
        self._ctrl[i.cylinder] = u
        self._u = u
        mujoco.mj_fwdActuation(m, d)
        mujoco.mj_Euler(m, d)
        if self.substeps > 1:
            mujoco.mj_step(m, d, self.substeps - 1)

    def _command(self, x_ref: float, v_ref: float, a_ref: float, x_meas: float) -> float:
        """A plug-in or external controller: the whole measurement in, a checked Command out. Its
        MU pressures act from the next tick's measurement on (rig and twin alike); its x_ref is
        recorded there in place of the emulated load's."""
        p_a, p_b = self.pressures()
        cmd = self.controller.command(Measurement(
            self.tick, self.time, self.dt, float(self._f_meas), float(x_meas), float(p_a), float(p_b),
            tuple(float(p) for p in self.mu_pressures()), float(x_ref), float(v_ref), float(a_ref)))
        self._p_next, self._x_ref_cmd = cmd.p_mu, cmd.x_ref
        if cmd.p_mu is not None:  # the record's pressure input: the command (a bundle's largest)
            self.pressure[self.tick + 1] = max(cmd.p_mu)
        return cmd.u

    def _tick_direct(self) -> None:
        ctrl = self.direct.ctrl
        if self._p_cmd is not None:  # the same MU pressure commands as the rig this tick
            for a, mu in zip(self._direct_fams, self._mu_of, strict=True):
                ctrl[a] = self._p_cmd[mu]
        elif self.task is None:
            p = self.pressure.item(self.tick)
            for a in self._direct_fams:
                ctrl[a] = p
        else:  # the desired system runs the same task and recruitment on its own state
            x = self.x_des()
            f = self.task_direct.demand(self.tick * self.dt, x, (x - self._x_des_prev) / self.dt)
            self._x_des_prev = x
            cmds = self.recruit_direct.commands(f, x / self.case.fam.L0)
            for a, mu in zip(self._direct_fams, self._mu_of, strict=True):
                ctrl[a] = cmds[mu]
        if self.force is not None:
            self.direct.xfrc_applied[self._mass, 2] = self.force.item(self.tick)
        if self.twin is None:
            mujoco.mj_step(self.direct_model, self.direct, self.substeps)
        else:
            self.twin.step(self.substeps)

    def _write(self, row: np.ndarray, x_des: float) -> None:
        """Fill ``row`` (COLUMNS order) with the state at the last measurement."""
        row[_T] = self.time
        row[_X_DES] = x_des
        row[_X_REF] = self.load.x if self._x_ref_cmd is None else self._x_ref_cmd
        row[_X_ACT] = self._qpos[self.idx.qpos]
        row[_F] = self._f_meas
        row[_P_A], row[_P_B] = self.pressures()
        row[_U] = self._u
        row[_SPOOL] = self.spool()
        row[_V_REF] = self.load.v

    def _tick(self, row: np.ndarray, trace: _Trace | None = None) -> None:
        """One control tick: measure, record the state at t_k into ``row`` (and ``trace``), then
        (unless the run is over) actuate the rig and step the twin through [t_k, t_k+1).
        Callbacks installed."""
        self._measure()
        t0 = time.perf_counter()
        x_des = self.x_des()
        self._twin_wall += time.perf_counter() - t0
        self._write(row, x_des)
        if trace is not None:
            trace.record(self)
        if self.tick >= self.n_ticks:
            return
        self._actuate()
        row[_U] = self._u  # the command chosen for this tick
        t0 = time.perf_counter()
        self._tick_direct()
        self._twin_wall += time.perf_counter() - t0
        self._p_cmd = self._p_next
        self.tick += 1
        self._check()

    def step(self) -> tuple[float, ...]:
        """Advance the rig and the twin one control tick (the viewer's path); return the row
        of :data:`COLUMNS` measured at the tick's start."""
        row = np.empty(len(COLUMNS))
        with callbacks.installed():
            self._tick(row)
        return tuple(float(v) for v in row)

    def _check(self) -> None:
        """After every tick: a non-finite or exploding state, any MuJoCo warning (in the rig,
        the twin or the emulated limb), or the emulated load beyond the stroke ends the run at
        once, with the tick's time (the result could not mean anything). The compiled loop makes
        the same checks and reports which one stopped it."""
        x = self._qpos[self.idx.qpos]
        warned = callbacks.mujoco_warnings()  # every MuJoCo warning while stepping lands here
        if (warned or not math.isfinite(x) or not math.isfinite(self.direct.qpos[0])
                or not math.isfinite(self.load.x)
                or abs(self.spool()) > compiled_loop.SPOOL_BOUND * self.case.valve.u_max):
            self._diverged()
        half = 0.5 * self.case.cylinder.stroke
        if abs(x) > half - 1e-4:
            self.hit_end_stop = True
        if abs(self.load.x) > half:
            self._beyond_stroke()

    def _diverged(self) -> None:
        warned = callbacks.mujoco_warnings()  # every MuJoCo warning while stepping lands here
        why = f" (MuJoCo: {_MJ_TIME.sub('', warned[0])})" if warned else ""
        warned.clear()  # reported here, once
        raise DivergenceError(
            f"case {self.case.name!r}: the simulation diverged at t = {self.time:.4f} s{why}; "
            f"try a smaller sim.timestep than {self.case.sim.timestep:g} s")

    def _beyond_stroke(self) -> None:
        half = 0.5 * self.case.cylinder.stroke
        raise DivergenceError(
            f"case {self.case.name!r}: at t = {self.time:.3f} s the emulated load is at "
            f"x_ref = {1e3 * self.load.x:.1f} mm, beyond the +-{1e3 * half:.1f} mm stroke "
            f"(the emulation is unstable: more damping, pi_ff or a faster loop)")

    def desired(self) -> compiled_loop.Desired:
        """The desired twin run alone from rest, to hand to :meth:`run` of any case with the same
        twin (the same FAM, load, pressure input, step and rate; :mod:`famsim.sim.batch`).
        Compiled mass-spring-damper cases under a pressure input only."""
        if self._compiled is None or not compiled_loop.shares_twin(self.case):
            raise ValueError(f"case {self.case.name!r}: only a compiled run of a mass-spring-damper "
                             "under a pressure input reads a shared twin")
        self.reset()
        with callbacks.installed():
            out = self._compiled.desired(self.load, self.controller, self.load_cell, self.lvdt, self.pressure,
                                         self.halt)
            if out is None:
                raise Halted(f"case {self.case.name!r}: the twin's run halted")
            warned = callbacks.mujoco_warnings()
            out = dataclasses.replace(out, warnings=tuple(warned))
            warned.clear()
        self.reset()
        return out

    def run(self, desired: compiled_loop.Desired | None = None) -> Record:
        """Run the case from rest to its duration; return the recorded arrays.

        ``wall_s`` is the emulation's wall time (rig, controller, recording), ``wall_desired_s``
        the twin's, timed apart inside the one loop. ``desired``: the twin's run of
        :meth:`desired`, read instead of stepping the twin (the same record; the twin's MjData
        stays at rest)."""
        if desired is not None and (self._compiled is None or not compiled_loop.shares_twin(self.case)):
            raise ValueError(f"case {self.case.name!r}: only a compiled run of a mass-spring-damper "
                             "under a pressure input reads a shared twin")
        self.reset()
        data = np.empty((self.n_ticks + 1, len(COLUMNS)))
        trace = _Trace(self)
        t0 = time.perf_counter()
        with callbacks.installed():
            if self._compiled is None:
                for k in range(self.n_ticks + 1):
                    self._tick(data[k], trace)
            else:
                self._run_compiled(data, trace, desired)
        wall = time.perf_counter() - t0 - self._twin_wall
        return Record(data, self.hit_end_stop, wall, self._twin_wall, trace.qpos, trace.mu_pressure,
                      trace.active, self.energy(), None if self.task is None else self.task.qadr,
                      self.pressure.copy(), None if self._builtin else self.controller.report(),
                      qpos_names(self.direct_model) if self.limb else None)

    def _run_compiled(self, data: np.ndarray, trace: _Trace, desired: compiled_loop.Desired | None) -> None:
        tasks = (None if self.task is None
                 else (self.task, self.task_direct, self.recruit, self.recruit_direct))
        out = self._compiled.run(self.load, self.controller, self.load_cell, self.lvdt, self.pressure, data,
                                 trace, tasks, desired, self.halt)
        self.tick, self._u, self._f_meas, self._twin_wall = out.tick, out.u, out.f_meas, out.twin_s
        if self.task is not None:
            self._x_des_prev = out.x_des_prev
        self.hit_end_stop = out.hit_end_stop
        if out.status == compiled_loop.DIVERGED:
            if desired is not None and out.tick == desired.stop:  # after the rig's, as they came
                callbacks.mujoco_warnings().extend(desired.warnings)
            self._diverged()
        if out.status == compiled_loop.BEYOND_STROKE:
            self._beyond_stroke()
        if out.status == compiled_loop.HALTED:
            raise Halted(f"case {self.case.name!r}: halted at t = {self.time:.4f} s")


class _Trace:
    """What a run records beside the rows, each tick at the measurement: the limbs' joint
    positions, the MU pressures of a bundle, the MUs a task recruits."""

    def __init__(self, sim: Simulation) -> None:
        n, self.nq = sim.n_ticks + 1, sim.direct_model.nq
        self.qpos = np.empty((n, 2 * self.nq)) if sim.limb else None
        # A bundle's MUs, or the one FAM a task commands (its pressure is no input then)
        self.mu_pressure = np.empty((n, sim.n_mu)) if sim.case.bundle.mu_fams or sim.task else None
        self.active = np.empty(n) if sim.task is not None else None

    def record(self, sim: Simulation) -> None:
        k = sim.tick
        if self.qpos is not None:
            self.qpos[k, :self.nq] = sim.load.data.qpos
            self.qpos[k, self.nq:] = sim.direct.qpos
        if self.mu_pressure is not None:
            self.mu_pressure[k] = sim.mu_pressures()
        if self.active is not None:
            self.active[k] = sim.recruit.active


def check_plugins(case: CaseConfig, source: str, key: str) -> None:
    """Build the case's plug-in controller, load and recruitment once and let them go, so that a
    broken one is one line naming the scene file and key before anything runs (the CLI)."""
    dt = 1.0 / case.controller.rate_hz
    if is_plugin(case.controller.type) or case.controller.type == "external":
        make_controller(case, cylinder_vector(case), dt, source, f"{key}.controller.type").close()
    if is_plugin(case.load.type):
        plugin_load(case, dt, source, f"{key}.load.type")
    if case.task.type != "none" and is_plugin(case.bundle.recruitment):
        b = case.bundle
        recruitment.make(b.recruitment, list(b.mu_fams or (1,)), fam_vector(case), b.supply_pressure,
                         source, f"{key}.bundle.recruitment")
