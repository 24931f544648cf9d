"""Model building: the dynamometer rig and the direct-coupled twin, from MJCF + a case config.

Both start from the shipped MJCF files and are edited through ``mujoco.MjSpec`` (masses, stroke,
friction, geometry that depends on L0, and the actuator user data that carry the physics
parameters to :mod:`famsim.callbacks`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from famsim import bundle, fam, hydraulics as hy
from famsim.callbacks import (ACTDIM, KIND_CYLINDER, KIND_CYLINDER_REDUCED, KIND_FAM, KIND_FAM_MU,
                              KIND_FAM_PNEUMATIC, NUSER, actuator_user)
from famsim.paths import mjcf_path
from famsim.scene import CaseConfig


def fam_vector(case: CaseConfig) -> np.ndarray:
    """The FAM parameter vector of :mod:`famsim.fam` for this case."""
    return fam.fam_params(case.fam.L0, math.radians(case.fam.theta0_deg))


def cylinder_vector(case: CaseConfig) -> np.ndarray:
    """The cylinder parameter vector of :mod:`famsim.hydraulics` for this case."""
    cyl, valve, fr = case.cylinder, case.valve, case.friction
    a_a, a_b = hy.piston_areas(cyl.bore, cyl.rod)
    p = np.zeros(hy.N_PARAMS)
    p[hy.A_A], p[hy.A_B] = a_a, a_b
    p[hy.V_A0], p[hy.V_B0] = cyl.dead_volume_a, cyl.dead_volume_b
    p[hy.L_S], p[hy.X0] = cyl.stroke, 0.5 * cyl.stroke  # x = 0 at mid-stroke (design.md 1)
    p[hy.E] = cyl.bulk_modulus
    p[hy.P_S], p[hy.P_T], p[hy.P_R] = cyl.supply_pressure, cyl.tank_pressure, cyl.relief_pressure
    p[hy.C_V], p[hy.DP_LAM] = valve.c_v, cyl.laminar_dp
    p[hy.OMEGA_V], p[hy.ZETA_V], p[hy.U_MAX] = 2 * math.pi * valve.bandwidth_hz, valve.damping, valve.u_max
    p[hy.F_C], p[hy.F_S], p[hy.V_STRIBECK] = fr.coulomb, fr.static, fr.stribeck_velocity
    p[hy.KV] = cyl.reduced_kv
    return p


def fam_names(case: CaseConfig) -> list[str]:
    """Tendon (and actuator) names of the bundle's FAMs: fam, fam_1, fam_2, ..."""
    return ["fam"] + [f"fam_{k}" for k in range(1, case.bundle.n_fams)]


def mu_of_fams(case: CaseConfig) -> list[int]:
    """The motor unit of each FAM, in :func:`fam_names` order."""
    return [j for j, n in enumerate(case.bundle.mu_fams or (1,)) for _ in range(n)]


def rope_tendon(tendon, case: CaseConfig) -> None:
    """A FAM's path as a rope: it cannot be stretched past L0 (a stiff, critically damped limit)."""
    tendon.range = [0.0, case.fam.L0]
    tendon.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    tendon.solref_limit = [0.002, 1.0]


def configure_fam_actuator(act, case: CaseConfig, mu: int) -> None:
    """A FAM's actuator: ctrl = pressure (instant MUs) or the MU's pressure command, the
    pressure then being the actuator's state, fed by the MU's valve (famsim.bundle)."""
    b = case.bundle
    act.gainprm[0] = 0.0
    act.biastype = mujoco.mjtBias.mjBIAS_USER
    act.ctrlrange = [0.0, 1e6]
    if b.mu_pressure == "instant":
        act.userdata = actuator_user(KIND_FAM, fam_vector(case))
        return
    if b.mu_pressure == "pneumatic":
        act.userdata = actuator_user(KIND_FAM_PNEUMATIC, np.concatenate([fam_vector(case), [b.tau, b.max_rate]]))
        act.dyntype = mujoco.mjtDyn.mjDYN_USER
        act.actdim = ACTDIM[KIND_FAM_PNEUMATIC]
        return
    n = (b.mu_fams or (1,))[mu]
    share = bundle.mu_fam_params(fam_vector(case), case.fam.r0, b.bulk_modulus, b.dead_volume / n,
                                 b.valve_flow / n / math.sqrt(b.supply_pressure), b.supply_pressure,
                                 b.tank_pressure, b.pressure_band)
    act.userdata = actuator_user(KIND_FAM_MU, share)
    act.dyntype = mujoco.mjtDyn.mjDYN_USER
    act.actdim = ACTDIM[KIND_FAM_MU]


def _configure_fam(spec: mujoco.MjSpec, case: CaseConfig) -> None:
    """The bundle's FAM tendons (rope-limited at L0) between sites fam_anchor and fam_clevis,
    on a ring of 18 mm when there are several, and their actuators."""
    spec.nuser_actuator = NUSER
    spec.option.timestep = case.sim.timestep
    spec.option.gravity = [0.0, 0.0, -case.sim.gravity]
    names, mus = fam_names(case), mu_of_fams(case)
    top, bottom = spec.site("fam_anchor"), spec.site("fam_clevis")
    centres = [np.array(top.pos), np.array(bottom.pos)]
    for k, (name, mu) in enumerate(zip(names, mus, strict=True)):
        # Several FAMs stand on a ring of 18 mm around the rod axis; one stays on it.
        angle = 2 * math.pi * k / len(names)
        offset = 0.018 * np.array([math.cos(angle), math.sin(angle), 0.0]) if len(names) > 1 else 0.0
        if k == 0:
            tendon, act = spec.tendon("fam"), spec.actuator("fam")
            top.pos, bottom.pos = centres[0] + offset, centres[1] + offset
        else:
            tendon = spec.add_tendon(name=name)
            for site, centre in zip((top, bottom), centres, strict=True):
                end = site.parent.add_site(name=f"{site.name}_{k}", pos=list(centre + offset))
                tendon.wrap_site(end.name)
            tendon.rgba = [0.15, 0.15, 0.15, 1.0]
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_TENDON)
        rope_tendon(tendon, case)
        tendon.width = case.fam.r0
        configure_fam_actuator(act, case, mu)


def _world_z(spec: mujoco.MjSpec, site: str) -> float:
    """World height of a site at qpos0 (bodies here have no rotation)."""
    s = spec.site(site)
    z, body = s.pos[2], s.parent
    while body.name != "world":
        z += body.pos[2]
        body = body.parent
    return float(z)


def _place_anchor(spec: mujoco.MjSpec, body: str, l0: float) -> None:
    """Move ``body`` (holding site fam_anchor) so the FAM is exactly l0 long at x = 0."""
    gap = _world_z(spec, "fam_anchor") - _world_z(spec, "fam_clevis")
    spec.body(body).pos[2] += l0 - gap


def rig_spec(case: CaseConfig) -> mujoco.MjSpec:
    """The dynamometer with this case's cylinder, valve, friction and FAM (uncompiled)."""
    spec = mujoco.MjSpec.from_file(str(mjcf_path("dynamometer.xml")))
    _configure_fam(spec, case)
    _place_anchor(spec, "crosshead", case.fam.L0)
    cyl, fr = case.cylinder, case.friction
    piston_mass = cyl.moving_mass - cyl.clevis_mass - cyl.load_cell_mass
    for geom, mass in (("piston_head", 0.55 * piston_mass), ("rod", 0.45 * piston_mass),
                       ("load_cell", cyl.load_cell_mass), ("clevis", cyl.clevis_mass)):
        spec.geom(geom).mass = mass
    joint = spec.joint("piston")
    joint.range = [-0.5 * cyl.stroke, 0.5 * cyl.stroke]
    joint.damping = [fr.viscous, 0.0, 0.0]  # MuJoCo 4: polynomial coefficients
    joint.frictionloss = fr.static  # Stribeck relief in the callback brings it down to F_C
    act = spec.actuator("cylinder")
    kind = KIND_CYLINDER if cyl.model == "full" else KIND_CYLINDER_REDUCED
    act.actdim = ACTDIM[kind]
    act.userdata = actuator_user(kind, cylinder_vector(case))
    act.ctrlrange = [-case.valve.u_max, case.valve.u_max]
    return spec


def direct_spec(case: CaseConfig) -> mujoco.MjSpec:
    """The desired system: the same FAM pulling the load directly (no cylinder): the
    mass-spring-damper of eq. 12, or the limb MJCF with the FAM on its path."""
    if case.load.type == "mjcf":
        from famsim.limbs import limb_spec

        return limb_spec(case, "direct")
    spec = mujoco.MjSpec.from_file(str(mjcf_path("msd_direct.xml")))
    _configure_fam(spec, case)
    _place_anchor(spec, "anchor", case.fam.L0)
    load = case.load
    spec.geom("mass").mass = load.m
    joint = spec.joint("x")
    joint.stiffness = [load.k, 0.0, 0.0]  # MuJoCo 4: polynomial coefficients
    joint.damping = [load.c, 0.0, 0.0]
    return spec


def build_rig(case: CaseConfig) -> mujoco.MjModel:
    return rig_spec(case).compile()


def build_direct(case: CaseConfig) -> mujoco.MjModel:
    return direct_spec(case).compile()


@dataclass(frozen=True)
class RigIndex:
    """Addresses in the rig model that the simulation reads every tick."""

    cylinder: int
    fam: int  # the first FAM
    fams: tuple[int, ...]  # every FAM of the bundle, in famsim.rig.fam_names order
    act_adr: int
    qpos: int
    qvel: int
    force_sensor: int
    force_axis_sign: float

    @classmethod
    def of(cls, m: mujoco.MjModel) -> RigIndex:
        cyl = m.actuator("cylinder").id
        joint = m.joint("piston")
        sensor = m.sensor("load_cell")
        # The force sensor reports the force on the clevis from the load cell in the sensor
        # frame (z up); the FAM's tension pulls the clevis up, so the cell holds it down.
        return cls(cylinder=cyl, fam=m.actuator("fam").id, fams=cls.of_fams(m), act_adr=int(m.actuator_actadr[cyl]),
                   qpos=int(joint.qposadr[0]), qvel=int(joint.dofadr[0]),
                   force_sensor=int(sensor.adr[0]) + 2, force_axis_sign=-1.0)


    @staticmethod
    def of_fams(m: mujoco.MjModel) -> tuple[int, ...]:
        """Actuator ids of the bundle's FAMs (fam, fam_1, ...) in a rig or a direct model."""
        names = [m.actuator(i).name for i in range(m.nu)]
        return tuple(i for i, n in enumerate(names) if n == "fam" or n.startswith("fam_"))
