"""A case's physics parameters as the kernels' vectors (:mod:`famsim.physics`)."""

from __future__ import annotations

import math

import numpy as np

from famsim.config.scene import CaseConfig
from famsim.physics import fam, hydraulics as hy


def fam_vector(case: CaseConfig, mu: int = 0) -> np.ndarray:
    """The FAM parameter vector of :mod:`famsim.physics.fam` for motor unit ``mu`` of this case
    (its ``bundle.mu_fam`` entry, else the case's ``fam``)."""
    f = case.fam_of(mu)
    h = f.hysteresis
    return fam.fam_params(f.L0, f.theta0, model=fam.MODELS[f.model], r0=f.radius, r_inner=f.r_inner or 0.0,
                          bladder_modulus=f.bladder_modulus, bladder_stiffness=f.bladder_stiffness,
                          eps_coeffs=f.eps_fit, f_coeffs=f.f_fit,
                          hyst_elements=h.elements if h.force > 0.0 else 0, hyst_stiffness=h.stiffness,
                          hyst_force=h.force, step=case.sim.timestep)


def cylinder_vector(case: CaseConfig) -> np.ndarray:
    """The cylinder parameter vector of :mod:`famsim.physics.hydraulics` for this case."""
    cyl, valve, fr = case.cylinder, case.valve, case.friction
    a_a, a_b = hy.piston_areas(cyl.bore, cyl.rod)
    p = np.zeros(hy.N_PARAMS)
    p[hy.A_A], p[hy.A_B] = a_a, a_b
    p[hy.V_A0], p[hy.V_B0] = cyl.dead_volume_a, cyl.dead_volume_b
    p[hy.L_S], p[hy.X0] = cyl.stroke, 0.5 * cyl.stroke  # x = 0 at mid-stroke (docs/conventions.md)
    p[hy.E] = cyl.bulk_modulus
    p[hy.P_S], p[hy.P_T], p[hy.P_R] = cyl.supply_pressure, cyl.tank_pressure, cyl.relief_pressure
    p[hy.C_V], p[hy.DP_LAM] = valve.c_v, cyl.laminar_dp
    p[hy.OMEGA_V], p[hy.ZETA_V], p[hy.U_MAX] = 2 * math.pi * valve.bandwidth_hz, valve.damping, valve.u_max
    p[hy.F_C], p[hy.F_S], p[hy.V_STRIBECK], p[hy.TAU_F] = fr.coulomb, fr.static, fr.stribeck_velocity, fr.memory_time
    p[hy.KV] = cyl.kv
    p[hy.C_LEAK_IN], p[hy.C_LEAK_EXT] = cyl.internal_leakage, cyl.external_leakage
    return p
