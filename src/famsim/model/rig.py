"""The dynamometer rig and the mass-spring-damper twin, from MJCF + a case config.

Both start from the shipped MJCF files and are edited through ``mujoco.MjSpec`` (masses, stroke,
friction, geometry that depends on L0, and the actuator user data that carry the physics
parameters to :mod:`famsim.physics.callbacks`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from famsim.config.paths import mjcf_path
from famsim.config.scene import CaseConfig
from famsim.model.actuators import configure_fam_actuator, fam_names, famsim_class, mu_of_fams, rope_tendon
from famsim.model.parameters import cylinder_vector
from famsim.model.variants import cylinder_variant
from famsim.physics.callbacks import NUSER, actuator_user

# Stiction of the piston seal as a hard MuJoCo friction-loss constraint: impedance d at MuJoCo's
# ceiling, and a reference time fixed in seconds (not in steps, so that the model, and where the
# piston sticks, does not change with h; MuJoCo needs it >= 2 h). Under a push F below F_S the
# piston then creeps at (1 - d)/d F / (m b), b = 2 / (d timeconst): 2.5e-6 m/s for 150 N on 3 kg.
FRICTION_IMPEDANCE = 0.9999
FRICTION_TIMECONST = 1e-3


def _configure_fam(spec: mujoco.MjSpec, case: CaseConfig) -> None:
    """The bundle's FAM tendons (rope-limited at L0) between sites fam_anchor and fam_clevis,
    on a ring of 18 mm when there are several, and their actuators. The anchor is placed for
    ``fam.L0``; an MU's FAM of another L0 hangs from a site that much higher or lower."""
    spec.nuser_actuator = NUSER
    spec.option.timestep = case.sim.timestep
    spec.option.gravity = [0.0, 0.0, -case.sim.gravity]
    names, mus = fam_names(case), mu_of_fams(case)
    own = famsim_class(spec)
    top, bottom = spec.site("fam_anchor"), spec.site("fam_clevis")
    centres = [np.array(top.pos), np.array(bottom.pos)]
    for k, (name, mu) in enumerate(zip(names, mus, strict=True)):
        # Several FAMs stand on a ring of 18 mm around the rod axis; one stays on it.
        angle = 2 * math.pi * k / len(names)
        offset = 0.018 * np.array([math.cos(angle), math.sin(angle), 0.0]) if len(names) > 1 else np.zeros(3)
        rise = np.array([0.0, 0.0, case.fam_of(mu).L0 - case.fam.L0])
        if k == 0:
            tendon, act = spec.tendon("fam"), spec.actuator("fam")
            top.pos, bottom.pos = centres[0] + offset + rise, centres[1] + offset
        else:
            tendon = spec.add_tendon(default=own, name=name)
            for site, centre in zip((top, bottom), (centres[0] + rise, centres[1]), strict=True):  # twins of the end sites
                end = site.parent.add_site(default=own, name=f"{site.name}_{k}", pos=list(centre + offset),
                                           type=site.type, size=site.size, group=site.group, rgba=site.rgba)
                tendon.wrap_site(end.name)
            tendon.rgba = [0.15, 0.15, 0.15, 1.0]
            act = spec.add_actuator(default=own, name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_TENDON)
        rope_tendon(tendon, case, mu)
        tendon.width = case.fam_of(mu).radius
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
    _place_anchor(spec, "crosshead", case.fam.L0)
    _configure_fam(spec, case)
    cyl, fr = case.cylinder, case.friction
    piston_mass = cyl.moving_mass - cyl.clevis_mass - cyl.load_cell_mass
    for geom, mass in (("piston_head", 0.55 * piston_mass), ("rod", 0.45 * piston_mass),
                       ("load_cell", cyl.load_cell_mass), ("clevis", cyl.clevis_mass)):
        spec.geom(geom).mass = mass
    variant, prm = cylinder_variant(cyl), cylinder_vector(case)
    joint = spec.joint("piston")
    joint.range = [-0.5 * cyl.stroke, 0.5 * cyl.stroke]
    # MuJoCo 4: polynomial coefficients; the linear one is integrated implicitly (the fast model's damper)
    joint.damping = [fr.viscous + variant.joint_damping(prm), 0.0, 0.0]
    joint.frictionloss = fr.static  # Stribeck relief in the callback brings it down to F_C
    # A hard friction-loss constraint (docs/model.md §4): MuJoCo's default soft one lets a piston
    # pushed below F_S creep (53 mm/s at 150 N); this one holds it to 2.5 um/s.
    joint.solref_friction = [FRICTION_TIMECONST, 1.0]
    joint.solimp_friction = [FRICTION_IMPEDANCE, FRICTION_IMPEDANCE, 0.001, 0.5, 2.0]
    act = spec.actuator("cylinder")
    act.actdim = variant.actdim
    act.userdata = actuator_user(variant.kind, prm)
    act.ctrlrange = [-case.valve.u_max, case.valve.u_max]
    return spec


def msd_spec(case: CaseConfig) -> mujoco.MjSpec:
    """The desired system of a mass-spring-damper load: the same FAM pulling the mass of eq. 12
    directly (no cylinder)."""
    spec = mujoco.MjSpec.from_file(str(mjcf_path("msd_direct.xml")))
    _place_anchor(spec, "anchor", case.fam.L0)
    _configure_fam(spec, case)
    load = case.load
    spec.geom("mass").mass = load.m
    joint = spec.joint("x")
    joint.stiffness = [load.k, 0.0, 0.0]  # MuJoCo 4: polynomial coefficients
    joint.damping = [load.c, 0.0, 0.0]
    return spec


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
