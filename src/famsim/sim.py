"""The simulation object: rig + callbacks + admittance controller + emulated load + desired twin.

One control tick (zero-order hold at the controller rate):
  1. read the load cell and the LVDT of the rig (noise, range, tare, filter);
  2. advance the emulated load under the measured force -> x_ref, v_ref, a_ref;
  3. position controller -> valve command; FAM pressure from the input profile;
  4. step the rig and the direct-coupled twin (same FAM, same load, no cylinder) through the
     tick with MuJoCo (famsim's callbacks supply the FAM and cylinder physics).

The viewer and the batch runner both drive this object; nothing downstream integrates physics.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from famsim import bundle, callbacks, hydraulics as hy, recruitment
from famsim.control import PositionController
from famsim.inputs import pressure_at
from famsim.limbs import MjcfLoad, rest_qpos
from famsim.loads import Load, MassSpringDamper
from famsim.rig import RigIndex, build_direct, build_rig, cylinder_vector, fam_vector, mu_of_fams
from famsim.scene import CaseConfig, ControllerConfig, PressureConfig, validate_case
from famsim.sensors import LoadCell, Lvdt
from famsim.task import JointTask

COLUMNS = ("t", "x_des", "x_ref", "x_act", "F_cell", "P_A", "P_B", "u_cmd", "spool")


class DivergenceError(RuntimeError):
    """The physics blew up (non-finite state or MuJoCo's bad-acceleration warning)."""


@dataclass(frozen=True)
class Record:
    """Arrays sampled at the control rate, one row per tick (columns: :data:`COLUMNS`)."""

    data: np.ndarray
    hit_end_stop: bool
    wall_s: float = float("nan")  # emulation (rig + controller + recording) wall time
    wall_desired_s: float = float("nan")  # direct-coupled twin wall time
    limb_qpos: np.ndarray | None = None  # limb loads: emulated qpos | twin qpos, one row a tick
    mu_pressure: np.ndarray | None = None  # bundles: each MU's pressure in the rig, one row a tick
    active_mus: np.ndarray | None = None  # tasks: MUs recruited at each tick
    energy: dict | None = None  # hydraulic MUs: Simulation.energy() at the end
    task_qadr: int | None = None  # tasks: the tracked joint's column in each half of limb_qpos

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, COLUMNS.index(name)]


@dataclass(frozen=True)
class Snapshot:
    """Everything needed to resume a run exactly: MuJoCo states (act holds the chamber psi and
    the spool) and the controller-side states."""

    tick: int
    rig: np.ndarray
    direct: np.ndarray
    load: object
    integral: float
    filter: tuple[float, float, bool] | None
    task: tuple | None = None  # task integrals, recruitment controllers (copies), twin's last x


_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


class Simulation:
    def __init__(self, case: CaseConfig) -> None:
        validate_case(case, key=case.name)
        self.case = case
        self.dt = 1.0 / case.controller.rate_hz
        self.substeps = case.substeps
        self.n_ticks = case.n_ticks
        self.rig_model = build_rig(case)
        self.direct_model = build_direct(case)
        self.rig = mujoco.MjData(self.rig_model)
        self.direct = mujoco.MjData(self.direct_model)
        self.idx = RigIndex.of(self.rig_model)
        # Views into MjData, looked up once: the tick loop is Python and runs 10^3 times per s.
        self._ctrl, self._qpos, self._sensordata = self.rig.ctrl, self.rig.qpos, self.rig.sensordata
        self.cyl = cylinder_vector(case)
        g = case.sim.gravity
        if case.load.type == "mjcf":
            self.load: Load = MjcfLoad(case, self.dt)
            self._direct_rest = rest_qpos(self.direct_model, case.load.rest_key, str(case.load.file))
        else:
            self.load = MassSpringDamper(case.load.m, case.load.k, case.load.c, g, self.dt)
            self._direct_rest = self.direct_model.qpos0.copy()
        self._direct_fams = RigIndex.of_fams(self.direct_model)
        self._mu_of = mu_of_fams(case)
        self.task = self.task_direct = None
        if case.task.type != "none":  # the FAM (bundle) tracks a joint angle: closed-loop pressure
            self.task = JointTask(case, self.load.model, self.load.rest, self.dt)
            self.task_direct = JointTask(case, self.load.model, self.load.rest, self.dt)
        self._direct_tendon = self.direct_model.tendon("fam").id
        self.controller = PositionController(case.controller, self.cyl, self.dt)
        s = case.sensors
        rng = np.random.default_rng(s.seed)
        n = self.n_ticks + 1
        tare = case.cylinder.clevis_mass * g if s.tare else 0.0
        self.load_cell = LoadCell(s.load_cell_noise, s.load_cell_full_scale, tare, s.filter_hz,
                                  self.dt, rng, n)
        self.lvdt = Lvdt(s.lvdt_noise, rng, n)
        # The pressure input at every tick, as Python floats (the tick loop reads one a tick).
        self.pressure = [pressure_at(case.pressure, k * self.dt) for k in range(n)]
        self.reset()

    # ------------------------------------------------------------------ state

    def reset(self) -> None:
        """Rest state at t = 0: piston at mid-stroke held by the oil, FAM unpressurized and taut
        at L0, emulated and twin loads on the rope."""
        m, d, i = self.rig_model, self.rig, self.idx
        mujoco.mj_resetData(m, d)
        mujoco.mj_resetData(self.direct_model, self.direct)
        self.direct.qpos[:] = self._direct_rest
        full = self.case.cylinder.model == "full"
        if full:
            weight = -self.case.cylinder.moving_mass * self.case.sim.gravity
            pa, pb = hy.rest_pressures(self.cyl, weight)
            va, vb = hy.chamber_volumes(0.0, self.cyl)
            d.act[i.act_adr + hy.PSI_A] = hy.psi_from_pressure(pa, va, va, self.cyl[hy.E])
            d.act[i.act_adr + hy.PSI_B] = hy.psi_from_pressure(pb, vb, vb, self.cyl[hy.E])
        self.load.reset()
        self.controller.reset()
        if self.task is not None:
            mus, prm, supply = list(self.case.bundle.mu_fams or (1,)), fam_vector(self.case), self.case.bundle.supply_pressure
            self.recruit = recruitment.make(self.case.bundle.recruitment, mus, prm, supply)
            self.recruit_direct = recruitment.make(self.case.bundle.recruitment, mus, prm, supply)
            self.task.reset()
            self.task_direct.reset()
            self._x_des_prev = 0.0
        self.load_cell.reset()
        self.tick = 0
        with callbacks.installed():
            mujoco.mj_forward(m, d)
            mujoco.mj_forward(self.direct_model, self.direct)
        self._u = 0.0
        self._f_meas = 0.0
        self.hit_end_stop = False

    def snapshot(self) -> Snapshot:
        def state(m, d):
            out = np.empty(mujoco.mj_stateSize(m, _STATE))
            mujoco.mj_getState(m, d, out, _STATE)
            return out

        f = self.load_cell.filter
        task = None
        if self.task is not None:
            task = (self.task.integral, self.task_direct.integral, copy.deepcopy(self.recruit),
                    copy.deepcopy(self.recruit_direct), self._x_des_prev)
        return Snapshot(self.tick, state(self.rig_model, self.rig),
                        state(self.direct_model, self.direct), self.load.state(),
                        self.controller.integral, (f.z1, f.z2, f._primed) if f else None, task)

    def restore(self, snap: Snapshot) -> None:
        mujoco.mj_setState(self.rig_model, self.rig, snap.rig, _STATE)
        mujoco.mj_setState(self.direct_model, self.direct, snap.direct, _STATE)
        self.tick = snap.tick
        self.load.set_state(snap.load)
        self.controller.integral = snap.integral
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
        """Change the FAM pressure input from the present tick on (the viewer's live knob)."""
        self.case = dataclasses.replace(self.case, pressure=cfg)
        for k in range(self.tick, len(self.pressure)):
            self.pressure[k] = pressure_at(cfg, k * self.dt)

    def set_controller(self, cfg: ControllerConfig) -> None:
        """Change the position controller's type or gains now, keeping its integral state."""
        integral = self.controller.integral
        self.case = dataclasses.replace(self.case, controller=cfg)
        self.controller = PositionController(cfg, self.cyl, self.dt)
        self.controller.integral = integral

    # ------------------------------------------------------------------ readouts

    @property
    def time(self) -> float:
        return self.tick * self.dt

    def pressures(self) -> tuple[float, float]:
        """Chamber pressures (P_A, P_B) now; NaN for the reduced-order cylinder."""
        return self._pressures(self.rig.qpos[self.idx.qpos], *self._psi())

    def _psi(self) -> tuple[float, float]:
        a = self.rig.act
        return float(a[self.idx.act_adr + hy.PSI_A]), float(a[self.idx.act_adr + hy.PSI_B])

    def _pressures(self, x: float, psi_a: float, psi_b: float) -> tuple[float, float]:
        if self.case.cylinder.model != "full":
            return float("nan"), float("nan")
        pa, pb, _, _ = hy.chamber_pressures(float(x), psi_a, psi_b, self.cyl)
        return pa, pb

    def spool(self) -> float:
        k = hy.SPOOL if self.case.cylinder.model == "full" else hy.R_SPOOL
        return float(self.rig.act[self.idx.act_adr + k])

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
        if self.task is None:
            p = self.pressure[self.tick]
            for a in i.fams:  # every MU follows the pressure input together
                self._ctrl[a] = p
        else:  # the task's force demand, shared out among the MUs by the recruitment controller
            f = self.task.demand(self.tick * self.dt, self.load.x, self.load.v)
            cmds = self.recruit.commands(f, self._qpos[i.qpos] / self.case.fam.L0)
            for a, mu in zip(i.fams, self._mu_of, strict=True):
                self._ctrl[a] = cmds[mu]
        mujoco.mj_forward(self.rig_model, self.rig)
        self._f_meas = self.load_cell.read(self.tick, i.force_axis_sign * self._sensordata[i.force_sensor])

    def _actuate(self) -> None:
        i, d, m = self.idx, self.rig, self.rig_model
        x_ref, v_ref, a_ref = self.load.step(self._f_meas)
        u = self.controller.command(x_ref, v_ref, a_ref, self.lvdt.read(self.tick, self._qpos[i.qpos]))
        self._ctrl[i.cylinder] = u
        self._u = u
        mujoco.mj_fwdActuation(m, d)
        mujoco.mj_Euler(m, d)
        if self.substeps > 1:
            mujoco.mj_step(m, d, self.substeps - 1)

    def _tick_direct(self) -> None:
        ctrl = self.direct.ctrl
        if self.task is None:
            p = self.pressure[self.tick]
            for a in self._direct_fams:
                ctrl[a] = p
        else:  # the desired system runs the same task and recruitment on its own state
            x = self.x_des()
            f = self.task_direct.demand(self.tick * self.dt, x, (x - self._x_des_prev) / self.dt)
            self._x_des_prev = x
            cmds = self.recruit_direct.commands(f, x / self.case.fam.L0)
            for a, mu in zip(self._direct_fams, self._mu_of, strict=True):
                ctrl[a] = cmds[mu]
        mujoco.mj_step(self.direct_model, self.direct, self.substeps)

    def mu_pressures(self) -> list[float]:
        """Each MU's pressure in the rig now (its command for instant MUs)."""
        m, d, i = self.rig_model, self.rig, self.idx
        out = []
        for j in range(len(self.case.bundle.mu_fams or (1,))):
            a = i.fams[self._mu_of.index(j)]
            if self.case.bundle.mu_pressure == "instant":
                out.append(float(d.ctrl[a]))
            elif self.case.bundle.mu_pressure == "pneumatic":
                out.append(float(d.act[m.actuator_actadr[a]]))
            else:
                eps = d.qpos[i.qpos] / self.case.fam.L0
                out.append(float(bundle.mu_pressure(d.act[m.actuator_actadr[a]], eps, m.actuator_user[a, 1:])))
        return out

    def energy(self) -> dict | None:
        """Energy drawn and delivered by each MU of the rig's bundle so far (hydraulic MUs), J:
        supplied from its supply (P_S Q+), throttling in its valve ((P_S - P) Q+), exhausted to
        tank (P |Q-|), stored in the compressed fluid, fluid work on the FAMs (P dV), mechanical
        work (F v), the kappa-model's mismatch P dV - F v, and the balance residual."""
        if self.case.bundle.mu_pressure != "hydraulic":
            return None
        m, d, i = self.rig_model, self.rig, self.idx
        eps = d.qpos[i.qpos] / self.case.fam.L0
        mus = []
        for j in range(len(self.case.bundle.mu_fams or (1,))):
            acc = dict.fromkeys(("supplied", "throttling", "exhaust", "stored", "fluid_work",
                                 "mech_work", "mech_work_positive"), 0.0)
            for a, mu in zip(i.fams, self._mu_of, strict=True):
                if mu != j:
                    continue
                st, prm = d.act[m.actuator_actadr[a]:m.actuator_actadr[a] + bundle.ACTDIM], m.actuator_user[a, 1:]
                acc["supplied"] += st[bundle.E_SUPPLY]
                acc["throttling"] += st[bundle.E_SUPPLY] - st[bundle.E_IN]
                acc["exhaust"] += -st[bundle.E_OUT]
                acc["stored"] += bundle.stored_energy(bundle.mu_pressure(st[bundle.PSI], eps, prm), eps, prm)
                acc["fluid_work"] += st[bundle.W_FLUID]
                acc["mech_work"] += st[bundle.W_MECH]
                acc["mech_work_positive"] += st[bundle.W_MECH_POS]
            mus.append(acc)
        total = {k: sum(mu[k] for mu in mus) for k in mus[0]}
        for e in (*mus, total):
            e["mismatch"] = e["fluid_work"] - e["mech_work"]
            e["residual"] = e["supplied"] - (e["throttling"] + e["exhaust"] + e["stored"] + e["fluid_work"])
            e["efficiency"] = e["mech_work_positive"] / e["supplied"] if e["supplied"] > 0 else float("nan")
        return {"mus": mus, "bundle": total}

    def x_des(self) -> float:
        """The desired response now: the twin's FAM shortening from L0 (tendon length fresh,
        not the one mj_step computed before its last integration)."""
        m, d = self.direct_model, self.direct
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        return self.case.fam.L0 - float(d.ten_length[self._direct_tendon])

    def step(self) -> tuple[float, ...]:
        """Advance the rig and the twin one control tick (the viewer's path); return the row
        of :data:`COLUMNS` measured at the tick's start."""
        with callbacks.installed():
            self._measure()
            row = self.sample()
            self._actuate()
            row = row[:7] + (self._u,) + row[8:]  # the command chosen for this tick
            self._tick_direct()
            self.tick += 1
            self._check()
        return row

    def limb_qpos(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Joint positions of the emulated limb and of the direct-coupled one (limb loads)."""
        if self.case.load.type != "mjcf":
            return None
        return self.load.data.qpos.copy(), self.direct.qpos.copy()

    def sample(self) -> tuple[float, ...]:
        """The row of :data:`COLUMNS` at the last measurement."""
        pa, pb = self.pressures()
        return (self.time, self.x_des(), self.load.x,
                float(self.rig.qpos[self.idx.qpos]), self._f_meas, pa, pb, self._u, self.spool())

    def _check(self) -> None:
        bad = mujoco.mjtWarning.mjWARN_BADQACC
        x = self.rig.qpos[self.idx.qpos]
        if (self.rig.warning[bad].number or self.direct.warning[bad].number
                or not math.isfinite(x) or not math.isfinite(self.direct.qpos[0])):
            raise DivergenceError(
                f"case {self.case.name!r}: the simulation diverged at t = {self.time:.4f} s "
                f"(try a smaller sim.timestep than {self.case.sim.timestep:g} s)")
        half = 0.5 * self.case.cylinder.stroke
        if abs(x) > half - 1e-4:
            self.hit_end_stop = True
        if abs(self.load.x) > half:
            raise DivergenceError(
                f"case {self.case.name!r}: at t = {self.time:.3f} s the emulated load is at "
                f"x_ref = {1e3 * self.load.x:.1f} mm, beyond the +-{1e3 * half:.1f} mm stroke "
                f"(the emulation is unstable: more damping, pi_ff or a faster loop)")

    def run(self) -> Record:
        """Run the case from rest to its duration; return the recorded arrays.

        The twin does not depend on the rig (its only input is the pressure), so the two are
        run one after the other and timed apart: ``wall_s`` is the emulation alone.
        """
        self.reset()
        n = self.n_ticks
        rows = np.empty((n + 1, 7))  # x_ref, x_act, F_cell, psi_A, psi_B, spool, u_cmd
        x_des = np.empty(n + 1)
        limb = self.case.load.type == "mjcf"
        nq = self.direct_model.nq
        qpos = np.empty((n + 1, 2 * nq)) if limb else None
        n_mu = len(self.case.bundle.mu_fams or (1,))
        bundled = bool(self.case.bundle.mu_fams)
        mu_p = np.empty((n + 1, n_mu)) if bundled else None
        active = np.empty(n + 1) if self.task is not None else None
        d, act, q = self.rig, self.rig.act, self.idx.qpos
        full = self.case.cylinder.model == "full"
        adr = self.idx.act_adr
        k_spool = adr + (hy.SPOOL if full else hy.R_SPOOL)
        k_psi_b = adr + 1 if full else k_spool  # reduced: no chambers, column unused
        load, measure, actuate = self.load, self._measure, self._actuate
        with callbacks.installed():
            t0 = time.perf_counter()
            for k in range(n + 1):
                measure()
                x = d.qpos[q]
                row = rows[k]
                row[0], row[1], row[2] = load.x, x, self._f_meas
                row[3], row[4], row[5] = act[adr], act[k_psi_b], act[k_spool]
                if limb:
                    qpos[k, :nq] = self.load.data.qpos
                if bundled:
                    mu_p[k] = self.mu_pressures()
                if active is not None:
                    active[k] = self.recruit.active
                if k < n:
                    actuate()
                    self.tick += 1
                    if not k % 100:
                        self._check()
                row[6] = self._u
            self._check()
            wall = time.perf_counter() - t0
            self.tick = 0
            t0 = time.perf_counter()
            x_des[0] = self.x_des()
            if limb:
                qpos[0, nq:] = self.direct.qpos
            for k in range(1, n + 1):
                self._tick_direct()
                self.tick += 1
                x_des[k] = self.x_des()
                if limb:
                    qpos[k, nq:] = self.direct.qpos
            self._check()
            wall_direct = time.perf_counter() - t0
        pressures = np.array([self._pressures(x, pa, pb) for x, pa, pb in rows[:, [1, 3, 4]]])
        data = np.column_stack([np.arange(n + 1) * self.dt, x_des, rows[:, 0], rows[:, 1],
                                rows[:, 2], pressures, rows[:, 6], rows[:, 5]])
        return Record(data, self.hit_end_stop, wall, wall_direct, qpos, mu_p, active, self.energy(),
                      None if self.task is None else self.task.qadr)
