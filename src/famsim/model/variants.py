"""The model variants a case names, each resolved once into a small object.

``cylinder.model`` (full | reduced | fast) and ``bundle.mu_pressure`` (instant | hydraulic | pneumatic |
pneumatic_lag) are looked up here and nowhere else; everything downstream asks the resolved
object (its actuator kind and state size, its rest state, how to read its pressures, its stable
step).
"""

from __future__ import annotations

import math
from typing import Protocol

import mujoco
import numpy as np

from famsim.config.scene import BundleConfig, CaseConfig, CylinderConfig
from famsim.physics import bundle, fam, hydraulics as hy
from famsim.physics.callbacks import (ACTDIM, KIND_CYLINDER, KIND_CYLINDER_FAST, KIND_CYLINDER_REDUCED,
                                      KIND_FAM, KIND_FAM_GAS, KIND_FAM_LAG, KIND_FAM_MU, actuator_user)
from famsim.model.parameters import fam_vector

NAN2 = (float("nan"), float("nan"))


# ----------------------------------------------------------------------------- drive cylinder


class Cylinder(Protocol):
    kind: float  # actuator kind code for the callbacks
    actdim: int  # activation states of the cylinder actuator
    spool: int  # index of the spool position in those states
    has_chambers: bool

    def stable_step(self, prm: np.ndarray, moving_mass: float) -> float: ...

    def joint_damping(self, prm: np.ndarray) -> float: ...

    def rest_act(self, prm: np.ndarray, weight: float) -> np.ndarray: ...

    def pressures(self, x: float, act: np.ndarray, prm: np.ndarray) -> tuple[float, float]: ...


class FullOrderCylinder:
    """Chamber pressures as states (psi_A, psi_B), then the spool and its rate."""

    kind, actdim, spool, has_chambers = KIND_CYLINDER, ACTDIM[KIND_CYLINDER], hy.SPOOL, True

    def stable_step(self, prm: np.ndarray, moving_mass: float) -> float:
        """h * omega < 2 for the oil column at an end of the stroke (its stiffest)."""
        return 2.0 / hy.oil_column_omega(prm, moving_mass)

    def joint_damping(self, prm: np.ndarray) -> float:
        """Damping the variant adds to the piston joint beyond friction's viscous part, N s/m."""
        return 0.0

    def rest_act(self, prm: np.ndarray, weight: float) -> np.ndarray:
        """Chamber pressures that hold the piston still at mid-stroke against ``weight``."""
        pa, pb = hy.rest_pressures(prm, weight)
        va, vb = hy.chamber_volumes(0.0, prm)
        out = np.zeros(self.actdim)
        out[hy.PSI_A] = hy.psi_from_pressure(pa, va, va, prm[hy.E])
        out[hy.PSI_B] = hy.psi_from_pressure(pb, vb, vb, prm[hy.E])
        return out

    def pressures(self, x: float, act: np.ndarray, prm: np.ndarray) -> tuple[float, float]:
        pa, pb, _, _ = hy.chamber_pressures(float(x), float(act[hy.PSI_A]), float(act[hy.PSI_B]), prm)
        return pa, pb


class ReducedOrderCylinder:
    """Incompressible oil: only the spool is a state; the force is algebraic (stiff constraint)."""

    kind, actdim, spool, has_chambers = KIND_CYLINDER_REDUCED, ACTDIM[KIND_CYLINDER_REDUCED], hy.R_SPOOL, False

    def stable_step(self, prm: np.ndarray, moving_mass: float) -> float:
        """h * kv / m < 2 for the velocity constraint."""
        return 2.0 * moving_mass / prm[hy.KV]

    def joint_damping(self, prm: np.ndarray) -> float:
        return 0.0

    def rest_act(self, prm: np.ndarray, weight: float) -> np.ndarray:
        return np.zeros(self.actdim)

    def pressures(self, x: float, act: np.ndarray, prm: np.ndarray) -> tuple[float, float]:
        return NAN2


class FastCylinder(ReducedOrderCylinder):
    """The reduced-order cylinder with its stiff damper -kv v moved into the piston joint's
    damping, which MuJoCo's Euler integrates implicitly (docs/model.md §4.2): the same equations,
    stable at any step, so one physics step per control tick."""

    kind = KIND_CYLINDER_FAST

    def stable_step(self, prm: np.ndarray, moving_mass: float) -> float:
        """No limit of its own: backward Euler in the damper, and the explicit rest's slope in v
        below the damper's (:func:`famsim.physics.hydraulics.fast_force`)."""
        return math.inf

    def joint_damping(self, prm: np.ndarray) -> float:
        return float(prm[hy.KV])


_CYLINDERS: dict[str, type] = {"full": FullOrderCylinder, "reduced": ReducedOrderCylinder,
                               "fast": FastCylinder}


def cylinder_variant(cfg: CylinderConfig) -> Cylinder:
    return _CYLINDERS[cfg.model]()


# ----------------------------------------------------------------------------- MU pressure


class MuPressure(Protocol):
    has_energy: bool

    def configure(self, act: mujoco.MjsActuator, case: CaseConfig, mu: int) -> None: ...

    def pressure(self, m: mujoco.MjModel, d: mujoco.MjData, a: int, x: float) -> float: ...

    def stable_step(self, case: CaseConfig) -> float: ...


def _fam_actuator(act, kind: float, params: np.ndarray) -> None:
    """A FAM actuator of this kind: its states are the kind's, then its hysteresis elements'."""
    act.gainprm[0] = 0.0
    act.biastype = mujoco.mjtBias.mjBIAS_USER
    act.ctrlrange = [0.0, 1e6]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE  # also under a user's autolimits="false"
    act.userdata = actuator_user(kind, params)
    actdim = ACTDIM[kind] + fam.hysteresis_states(params)
    if actdim:
        act.dyntype = mujoco.mjtDyn.mjDYN_USER
        act.actdim = actdim


def _eps(m: mujoco.MjModel, a: int, x: float) -> float:
    return x / m.actuator_user[a, 1 + fam.L0]


class InstantMu:
    """Each MU at its commanded pressure (ctrl = pressure, Pa)."""

    has_energy = False

    def configure(self, act, case: CaseConfig, mu: int) -> None:
        _fam_actuator(act, KIND_FAM, fam_vector(case, mu))

    def pressure(self, m, d, a: int, x: float) -> float:
        return float(d.ctrl[a])

    def stable_step(self, case: CaseConfig) -> float:
        return math.inf


class PneumaticLagMu:
    """A first-order lag ``tau`` toward the command, rate-limited by the valve (one act state)."""

    has_energy = False

    def configure(self, act, case: CaseConfig, mu: int) -> None:
        b = case.bundle
        _fam_actuator(act, KIND_FAM_LAG, np.concatenate([fam_vector(case, mu), [b.tau, b.max_rate]]))

    def pressure(self, m, d, a: int, x: float) -> float:
        return float(d.act[m.actuator_actadr[a]])

    def stable_step(self, case: CaseConfig) -> float:
        return math.inf


def _share(case: CaseConfig, mu: int, **fluid) -> np.ndarray:
    """One FAM's share of MU ``mu``: its FAM, its share of the hose, the MU's valve and supply."""
    b = case.bundle
    n = (b.mu_fams or (1,))[mu]
    return bundle.mu_fam_params(fam_vector(case, mu), dead_volume=b.dead_volume / n, supply=b.supply_pressure,
                                band=b.pressure_band, **fluid)


class _FluidMu:
    """An MU whose pressure is a state fed by its valve, with energy integrals (bundle.ACTDIM)."""

    has_energy = True

    @staticmethod
    def _pressure(st: np.ndarray, eps: float, prm: np.ndarray) -> float: ...

    @staticmethod
    def _stored(st: np.ndarray, eps: float, prm: np.ndarray) -> float: ...

    def pressure(self, m, d, a: int, x: float) -> float:
        return float(self._pressure(d.act[m.actuator_actadr[a]:], _eps(m, a, x), m.actuator_user[a, 1:]))

    def energy(self, m: mujoco.MjModel, d: mujoco.MjData, fams: tuple[int, ...], mu_of: list[int], n_mu: int,
               x: float) -> dict:
        """Energy drawn and delivered by each MU so far, J: supplied from its supply, throttling in
        its valve, exhausted, stored in the compressed fluid, fluid work on the FAMs (P dV),
        mechanical work (F v), dissipated in the braids' hysteresis, the oil's compressibility term
        P^2 dV / (2E), the model's mismatch P dV - F v - hysteresis, and the balance residual
        (docs/model.md §10)."""
        mus = []
        for j in range(n_mu):
            acc = dict.fromkeys(("supplied", "throttling", "exhaust", "stored", "fluid_work", "mech_work",
                                 "mech_work_positive", "hysteresis", "compression"), 0.0)
            for a, mu in zip(fams, mu_of, strict=True):
                if mu != j:
                    continue
                prm = m.actuator_user[a, 1:]
                adr, eps = m.actuator_actadr[a], _eps(m, a, x)
                st = d.act[adr:adr + m.actuator_actnum[a]]
                acc["supplied"] += st[bundle.E_SUPPLY]
                acc["throttling"] += st[bundle.E_SUPPLY] - st[bundle.E_IN]
                acc["exhaust"] += -st[bundle.E_OUT]
                acc["stored"] += self._stored(st, eps, prm)
                acc["fluid_work"] += st[bundle.W_FLUID]
                acc["mech_work"] += st[bundle.W_MECH]
                acc["mech_work_positive"] += st[bundle.W_MECH_POS]
                acc["compression"] += st[bundle.W_COMP]
                if fam.hysteresis_states(prm):
                    acc["hysteresis"] += st[-1]
            mus.append(acc)
        total = {k: sum(mu[k] for mu in mus) for k in mus[0]}
        for e in (*mus, total):
            e["mismatch"] = e["fluid_work"] - e["mech_work"] - e["hysteresis"]
            e["residual"] = e["supplied"] - (e["throttling"] + e["exhaust"] + e["stored"] + e["fluid_work"]
                                             - e["compression"])
            e["efficiency"] = e["mech_work_positive"] / e["supplied"] if e["supplied"] > 0 else float("nan")
        return {"mus": mus, "bundle": total}


class HydraulicMu(_FluidMu):
    """Each MU fed by its own proportional valve (famsim.physics.bundle): psi and energy states."""

    def configure(self, act, case: CaseConfig, mu: int) -> None:
        b = case.bundle
        n = (b.mu_fams or (1,))[mu]
        share = _share(case, mu, valve_coeff=b.valve_flow / n / math.sqrt(b.supply_pressure),
                       tank=b.tank_pressure, bulk_modulus=b.bulk_modulus)
        _fam_actuator(act, KIND_FAM_MU, share)

    @staticmethod
    def _pressure(st, eps, prm):
        return bundle.mu_pressure(st[bundle.PSI], eps, prm)

    @staticmethod
    def _stored(st, eps, prm):
        return bundle.stored_energy(float(bundle.mu_pressure(st[bundle.PSI], eps, prm)), eps, prm)

    def stable_step(self, case: CaseConfig) -> float:
        """h * E / V c sqrt(P_S) / P_band < 2 for the MU pressure servo, at the smallest volume
        (FAM at rest plus its hose share)."""
        b = case.bundle
        limits = []
        for j, n in enumerate(b.mu_fams or (1,)):
            v = fam.fluid_volume(0.0, fam_vector(case, j)) + b.dead_volume / n
            c = b.valve_flow / n / math.sqrt(b.supply_pressure)
            limits.append(2.0 * b.pressure_band * v / (b.bulk_modulus * c * math.sqrt(b.supply_pressure)))
        return min(limits)


class PneumaticMu(_FluidMu):
    """Each MU fed by its own proportional pneumatic valve (ISO 6358), polytropic air in the FAMs
    and hose (famsim.physics.bundle): the air's mass and energy states."""

    def configure(self, act, case: CaseConfig, mu: int) -> None:
        b = case.bundle
        n = (b.mu_fams or (1,))[mu]
        share = _share(case, mu, valve_coeff=b.sonic_conductance / n, tank=0.0,
                       polytropic_index=b.polytropic_index, critical_ratio=b.critical_ratio)
        _fam_actuator(act, KIND_FAM_GAS, share)

    @staticmethod
    def _pressure(st, eps, prm):
        return bundle.gas_pressure(st[bundle.PSI], eps, prm)

    @staticmethod
    def _stored(st, eps, prm):
        return bundle.gas_stored_energy(float(st[bundle.PSI]), eps, prm)

    def stable_step(self, case: CaseConfig) -> float:
        """h lambda < 2 for the air's mass under the proportional valve, at the smallest volume:
        lambda = n C rho_0 P_S,abs^2 / (P_band m_0) bounds d(m')/dm (choked flow, P_abs / (m / m_0)
        below P_S,abs). Near the supply pressure the flow is capped so it cannot overshoot it."""
        b = case.bundle
        ps = b.supply_pressure + bundle.P_ATM
        limits = []
        for j, n in enumerate(b.mu_fams or (1,)):
            m0 = bundle.RHO_ATM * (fam.fluid_volume(0.0, fam_vector(case, j)) + b.dead_volume / n)
            lam = b.polytropic_index * b.sonic_conductance / n * bundle.RHO_ANR * ps * ps / (b.pressure_band * m0)
            limits.append(2.0 / lam if lam > 0.0 else math.inf)
        return min(limits)


_MU_PRESSURES: dict[str, type] = {"instant": InstantMu, "hydraulic": HydraulicMu, "pneumatic": PneumaticMu,
                                  "pneumatic_lag": PneumaticLagMu}


def mu_variant(cfg: BundleConfig) -> MuPressure:
    return _MU_PRESSURES[cfg.mu_pressure]()
