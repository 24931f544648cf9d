"""Checks of a case that need the physics or the model: the largest stable physics step of each
stiff mode (the MU pressure servo, the oil column or velocity constraint, the valve spool), the
limb model a load names, a user's recruitment class.

A scene is validated in two passes: field types, ranges and relations when it is read
(:func:`famsim.config.scene.validate_case`), then these before any case runs, so that a scene
fails whole, with the scene file and the key in its one line, or not at all.
"""

from __future__ import annotations

import math

import mujoco

from famsim.config.plugins import build_recruitment
from famsim.config.scene import CaseConfig, Scene, validate_case
from famsim.errors import ModelError, SceneError, brief
from famsim.model.build import build_direct, direct_rest, is_limb
from famsim.model.parameters import cylinder_vector, fam_vector
from famsim.model.variants import cylinder_variant, mu_variant
from famsim.records import COLUMNS, MAX_BYTES


def stable_step(case: CaseConfig) -> float:
    """Largest stable physics step of the rig's cylinder: h * omega < 2 for its stiffest mode,
    the oil column at an end of the stroke (full model) or the velocity constraint (reduced)."""
    return cylinder_variant(case.cylinder).stable_step(cylinder_vector(case), case.cylinder.moving_mass)


def spool_step_bound(zeta: float) -> float:
    """The largest stable h * omega_v of the valve spool, u'' = omega_v^2 (u_cmd - u) - 2 zeta
    omega_v u', under MuJoCo's Euler step of its activations (explicit: u and u' both advance
    on the rates of the step's start).

    Explicit Euler maps each eigenvalue lambda to 1 + h lambda, stable while |1 + h lambda| < 1.
    Underdamped (zeta < 1), lambda = omega (-zeta +- i sqrt(1 - zeta^2)):
    |1 + h lambda|^2 = 1 - 2 zeta h omega + (h omega)^2 < 1  <=>  h omega < 2 zeta.
    Overdamped, the faster real root omega (zeta + sqrt(zeta^2 - 1)) needs h |lambda| < 2:
    h omega < 2 / (zeta + sqrt(zeta^2 - 1)). Both give 2 at zeta = 1. (Measured on the rig:
    2000 Hz, zeta 0.05 runs at h omega = 0.90 x the bound and diverges at 1.26 x; 1000 Hz,
    zeta 0.7 likewise at 0.90 x and 1.12 x; 300 Hz, zeta 3 at 1.37 x sends the spool to 1e289.)
    """
    return 2.0 * zeta if zeta <= 1.0 else 2.0 / (zeta + math.sqrt(zeta * zeta - 1.0))


def record_bytes(case: CaseConfig) -> int:
    """The memory a run's record takes: its rows (:data:`~famsim.records.COLUMNS`), the pressure
    input, the two sensors' noise and a bundle's MU pressures, 8 bytes each a tick (a limb's joint
    positions add theirs)."""
    width = len(COLUMNS) + 3 + len(case.bundle.mu_fams)
    return 8 * width * (case.n_ticks + 1)


def check_record_size(case: CaseConfig, source: str, key: str) -> None:
    """A run is held in memory whole (its metrics read every tick): refuse, before it starts, one
    whose record would pass the size a recording is read back at (:data:`~famsim.records.MAX_BYTES`)."""
    size = record_bytes(case)
    if size > MAX_BYTES:
        longest = MAX_BYTES / size * case.sim.duration
        raise SceneError(source, f"{key}.sim.duration",
                         f"{case.sim.duration:g} s at controller.rate_hz {case.controller.rate_hz:g} records "
                         f"{case.n_ticks + 1:.3g} ticks, {size / 1e9:.2f} GB in memory; allowed: up to "
                         f"{MAX_BYTES / 1e9:.2f} GB (sim.duration <= {math.floor(longest):g} s at this rate)")


def check_case(case: CaseConfig, source: str = "<config>", key: str = "case") -> None:
    """Every check of a case (SceneError naming ``source`` and ``key`` if one fails)."""
    validate_case(case, source, key)
    for j in range(len(case.bundle.mu_fam) or 1):
        try:
            fam_vector(case, j)
        except ValueError as exc:  # fit coefficients that give no continuous kappa model
            where = f"bundle.mu_fam[{j}]" if case.bundle.mu_fam else "fam"
            raise SceneError(source, f"{key}.{where}.eps_fit", str(exc)) from None
    check_record_size(case, source, key)
    h = case.sim.timestep
    h_mu = mu_variant(case.bundle).stable_step(case)
    if h >= h_mu:
        raise SceneError(source, f"{key}.sim.timestep",
                         f"{h:g} s is past the stability limit of the MU valves' pressure loop; "
                         f"allowed: < {h_mu:.3g} s (or a wider bundle.pressure_band)")
    if h > case.friction.memory_time:  # the relief's lag is stepped explicitly: monotone for h <= tau_F
        raise SceneError(source, f"{key}.friction.memory_time",
                         f"{case.friction.memory_time:g} s is shorter than sim.timestep ({h:g} s); allowed: >= {h:g} s")
    h_max = stable_step(case)
    if h >= h_max:
        raise SceneError(source, f"{key}.sim.timestep",
                         f"{h:g} s is past the stability limit of this cylinder model; "
                         f"allowed: < {h_max:.3g} s")
    v = case.valve
    bound, omega = spool_step_bound(v.damping), 2.0 * math.pi * v.bandwidth_hz
    if h * omega >= bound:  # the spool: only a faster or less damped valve than the default reaches it
        raise SceneError(source, f"{key}.valve.bandwidth_hz",
                         f"{v.bandwidth_hz:g} Hz with valve.damping {v.damping:g} is past the spool's "
                         f"stability limit at sim.timestep {h:g} s; "
                         f"allowed: < {bound / (2.0 * math.pi * h):.3g} Hz "
                         f"(or sim.timestep < {bound / omega:.3g} s)")
    if is_limb(case):
        _check_limb(case, source, key)
    b = case.bundle
    if b.recruitment not in ("all", "orderly"):  # a user's class (with a task): built once now
        build_recruitment(b.recruitment, b.mu_fams or (1,), fam_vector(case), b.supply_pressure,
                          source, f"{key}.bundle.recruitment")


def _check_limb(case: CaseConfig, source: str, key: str) -> None:
    """The limb compiles with the FAM's path (sites, tendon, rest keyframe), has a joint that
    the FAM moves, and has the task's joint as a hinge."""
    try:
        model = build_direct(case)
        rest = direct_rest(case, model)
    except ModelError as exc:  # name the scene's key too: the MJCF is only where it went wrong
        raise ModelError(source, f"{key}.load", str(exc)) from None
    if model.nv == 0:
        raise ModelError(source, f"{key}.load.file", f"{case.load.file}: the limb has no joint: "
                         "nothing for the FAM to move")
    data = mujoco.MjData(model)
    data.qpos[:] = rest
    mujoco.mj_fwdPosition(model, data)
    if not data.ten_J[model.tendon("fam").id].any():
        raise ModelError(source, f"{key}.load.insertion", f"the FAM's path in {case.load.file} does "
                         "not change length as any joint moves: put its ends on different bodies")
    joint = case.task.joint
    if case.task.type == "none" or joint is None:
        return
    names = [model.joint(j).name for j in range(model.njnt)]
    if joint not in names:
        raise SceneError(source, f"{key}.task.joint", f"{brief(joint)} is not a joint of "
                         f"{case.load.file}; its joints: {', '.join(names) or 'none'}")
    if model.jnt_type[model.joint(joint).id] != mujoco.mjtJoint.mjJNT_HINGE:
        raise SceneError(source, f"{key}.task.joint", f"{brief(joint)} is not a hinge; a task tracks "
                         "a hinge's angle")


def check_scene(scene: Scene) -> Scene:
    """Check every case of a scene as read from its file; return it."""
    for i, case in enumerate(scene.cases):
        check_case(case, scene.source, f"cases[{i}]")
    return scene

