"""The admittance the FAM feels, from a linear model of the rig's loop (docs/model.md §9.1).

The FAM applies a force F to the clevis and moves with the piston, x_act. The *desired*
admittance is the mass-spring-damper's, ``Y_des = 1 / (m s^2 + c s + k)``. The *emulated* one,
``Y_emu = X_act / F``, is the rig's loop linearized at the operating point, s = j omega,
z = e^(sT), T = 1/rate_hz:

- spool ``G_v = omega_v^2 / (s^2 + 2 zeta_v omega_v s + omega_v^2)``; valve velocity gain ``g``
  (the mean of the extending and retracting gains at the operating load: the fundamental of the
  kinked gain for a symmetric oscillation);
- piston ``m_p`` with the seals' viscous ``sigma_v`` on the oil column, which pushes with
  ``Z_c (g u - s x)``: a spring ``Z_c = k_oil / s``, ``k_oil = E (A_A^2/V_A + A_B^2/V_B)`` at
  x_op (full model), or the damper ``Z_c = k_v`` of the reduced model. With ``D = m_p s^2 +
  sigma_v s + Z_c s``: ``X = P_U U + P_F F``, ``P_U = g Z_c G_v / D``, ``P_F = 1 / D``;
- zero-order hold of the command, ``H_0 = (1 - e^(-sT)) / (sT)`` (famsim measures and actuates
  at the same instant: no computation delay beyond the hold);
- load cell ``F_s - m_t s^2 X`` (the clevis inertia), then the Butterworth ``L(z)`` (or 1);
- the emulated load integrated exactly over the tick and read at its end:
  ``[X_ref, V_ref] = z (zI - Phi)^-1 Gamma F_cell``, ``A_ref = (1 - c V_ref - k X_ref) / m``;
- PI ``C(z) = K_p + K_i T / (z - 1)``; pi_ff adds ``(V_ref + T_lead A_ref) / g_ff``;
  ``u = Q F_cell - C X`` with ``Q = C M_x (+ (M_v + T_lead M_a) / g_ff)``.

Solving the loop (the sampled signals taken at their fundamental, aliases neglected)::

    Y_emu = (P_F + P_U H_0 Q L (1 + b)) / (1 + P_U H_0 (C + Q L (m_t s^2 - b k_F)))

``b = (1 - w)(1 - z^-1) / (w + (1 - w) z^-1)``, w = (1 + h/T)/2, is famsim's own: the FAM
pressure is held per tick, and the load cell, read after the tick's new pressure is applied,
sees a force step that the semi-implicit integrator applies half a physics step early (see
:func:`famsim.metrics.frf.felt_force`). A rig with a continuous FAM pressure has b = 0
(:func:`emulated_admittance` with ``held=False``).

Coupled to the FAM (F = g_P P - k_F x) the loop closes through ``1 + k_F Y_emu``: its Nyquist
plot (b = 0, since the pressure is not part of the loop) decides stability, and its real part
the passivity of ``Z = 1 / (s Y_emu)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from famsim.config.scene import CaseConfig, with_overrides
from famsim.model.parameters import cylinder_vector, fam_vector
from famsim.model.variants import cylinder_variant
from famsim.physics import fam, hydraulics as hy
from famsim.sim.inputs import excitation
from famsim.sim.loads import expm
from famsim.sim.sensors import Butterworth2


@dataclass(frozen=True)
class OperatingPoint:
    """The desired system at rest at ``pressure.value``: FAM contraction, its force, its stiffness."""

    x: float  # m
    force: float  # N
    k_fam: float  # N/m, -dF/dx
    lifts: bool  # False: m g exceeds what the FAM pulls at x = 0 (the load rests on the rope)


def operating_point(case: CaseConfig) -> OperatingPoint:
    """Static equilibrium F(P, x/L0) = m g + k x of the desired load (bisection on the
    decreasing F - m g - k x over the FAM's free contraction)."""
    prm, p, l0 = fam_vector(case), case.pressure.value, case.fam.L0
    load, g = case.load, case.sim.gravity

    def excess(x: float) -> float:
        return fam.fam_force(p, x / l0, prm) - load.m * g - load.k * x

    if excess(0.0) <= 0.0:
        return OperatingPoint(0.0, load.m * g, 0.0, False)
    lo, hi = 0.0, l0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) > 0.0 else (lo, mid)
    x = 0.5 * (lo + hi)
    return OperatingPoint(x, load.m * g + load.k * x, float(fam.fam_stiffness(p, x / l0, prm)), True)


def desired_excursion(case: CaseConfig, op: OperatingPoint) -> tuple[float, float]:
    """Least and greatest x (m) of the desired system's periodic response to the case's
    excitation, from its linearization: X/P = g_P Y_des / (1 + k_F Y_des), g_P = dF/dP at x_op,
    or, for a clevis force (``pressure.input: force``), X/F_e = Y_des / (1 + k_F Y_des) (one
    period of the held excitation, by FFT)."""
    p, rate = case.pressure, case.controller.rate_hz
    n = round(rate / p.f1_hz)
    peak = p.force_amplitude if p.force_input else p.amplitude
    u = peak * np.array([excitation(p, k / rate) for k in range(n)])
    f = np.fft.rfftfreq(n, 1.0 / rate)
    prm, eps, dp = fam_vector(case), op.x / case.fam.L0, 1e-3 * p.value
    g_p = 1.0 if p.force_input else (
        (fam.fam_force(p.value + dp, eps, prm) - fam.fam_force(p.value - dp, eps, prm)) / (2.0 * dp))
    load = case.load
    s = 2j * np.pi * f
    gain = g_p / (load.m * s**2 + load.c * s + load.k + op.k_fam)  # g_P Y / (1 + k_F Y)
    x = np.fft.irfft(gain * np.fft.rfft(u), n)
    return op.x + float(x.min()), op.x + float(x.max())


def desired_admittance(case: CaseConfig, f: np.ndarray) -> np.ndarray:
    """Y_des(j 2 pi f) = 1 / (m s^2 + c s + k), m/N."""
    s = 2j * np.pi * np.asarray(f, float)
    load = case.load
    return 1.0 / (load.m * s**2 + load.c * s + load.k)


def _emulated_load(case: CaseConfig, z: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """M_x, M_v: the emulated load's position and velocity at the end of the tick per unit held
    force, z (zI - Phi)^-1 Gamma with Phi, Gamma of the exact hold (famsim.sim.loads)."""
    m, k, c = case.load.m, case.load.k, case.load.c
    e = expm(np.array([[0.0, 1.0, 0.0], [-k / m, -c / m, 1.0 / m], [0.0, 0.0, 0.0]]) * dt)
    (p00, p01, g0), (p10, p11, g1) = e[0], e[1]
    det = (z - p00) * (z - p11) - p01 * p10
    return z * ((z - p11) * g0 + p01 * g1) / det, z * (p10 * g0 + (z - p00) * g1) / det


def _valve_gain(cyl: np.ndarray, force: float) -> float:
    """Mean of the extending and retracting velocity gains (m/s per V) at cylinder force ``force``."""
    return 0.5 * (hy.valve_velocity(1.0, force, cyl) - hy.valve_velocity(-1.0, force, cyl))


def _loop(case: CaseConfig, f: np.ndarray, op: OperatingPoint):
    """The loop's pieces at f: P_F, P_U H_0, C, Q L, s, z."""
    cyl, ctl = cylinder_vector(case), case.controller
    dt = 1.0 / ctl.rate_hz
    s = 2j * np.pi * np.asarray(f, float)
    z = np.exp(s * dt)
    w_v, z_v = cyl[hy.OMEGA_V], cyl[hy.ZETA_V]
    spool = w_v**2 / (s**2 + 2.0 * z_v * w_v * s + w_v**2)
    if cylinder_variant(case.cylinder).has_chambers:  # the oil column; else the velocity constraint
        v_a, v_b = hy.chamber_volumes(op.x, cyl)
        z_c = cyl[hy.E] * (cyl[hy.A_A] ** 2 / v_a + cyl[hy.A_B] ** 2 / v_b) / s
    else:
        z_c = cyl[hy.KV]
    m_p = case.cylinder.moving_mass
    d = m_p * s**2 + case.friction.viscous * s + z_c * s
    f_cyl = m_p * case.sim.gravity - op.force  # what the chambers hold at rest
    plant_u = _valve_gain(cyl, f_cyl) * z_c * spool / d
    hold = (1.0 - np.exp(-s * dt)) / (s * dt)
    m_x, m_v = _emulated_load(case, z, dt)
    pi = ctl.kp + ctl.ki * dt / (z - 1.0)
    q = pi * m_x
    if ctl.type == "pi_ff":
        lead = 2.0 * z_v / w_v if ctl.ff_lead_s is None else ctl.ff_lead_s
        m_a = (1.0 - case.load.c * m_v - case.load.k * m_x) / case.load.m
        q = q + (m_v + lead * m_a) / _valve_gain(cyl, 0.0)
    if case.sensors.filter_hz:
        bw, zi = Butterworth2(case.sensors.filter_hz, dt), 1.0 / z
        q = q * (bw.b0 + bw.b1 * zi + bw.b2 * zi**2) / (1.0 + bw.a1 * zi + bw.a2 * zi**2)
    return 1.0 / d, plant_u * hold, pi, q, s, z


def emulated_admittance(case: CaseConfig, f: np.ndarray, op: OperatingPoint, held: bool = True) -> np.ndarray:
    """Y_emu(j 2 pi f) = X_act / F of the linear loop model (module docstring), m/N; ``held``
    includes famsim's per-tick FAM pressure (b), else the rig's response to a continuous force."""
    p_f, p_uh, pi, q, s, z = _loop(case, f, op)
    b = 0.0
    if held:
        w = 0.5 * (1.0 + case.sim.timestep * case.controller.rate_hz)
        b = (1.0 - w) * (1.0 - 1.0 / z) / (w + (1.0 - w) / z)
    m_t = case.cylinder.clevis_mass
    return (p_f + p_uh * q * (1.0 + b)) / (1.0 + p_uh * (pi + q * (m_t * s**2 - b * op.k_fam)))


def _nyquist_grid(case: CaseConfig) -> np.ndarray:
    """Frequencies (Hz) fine enough for the winding of 1 + k_F Y_emu: a log grid to five times
    the control rate, dense around the emulated load's own resonance (as sharp as its damping)."""
    load = case.load
    f0 = math.sqrt(load.k / load.m) / (2.0 * math.pi)
    zeta = max(load.zeta, 1e-6)
    local = f0 * (1.0 + np.linspace(-30.0, 30.0, 601) * zeta)
    grid = np.geomspace(1e-3, 5.0 * case.controller.rate_hz, 6000)
    return np.unique(np.concatenate([grid, local[local > 0.0]]))


def coupled_stable(case: CaseConfig, op: OperatingPoint | None = None) -> bool:
    """Whether the FAM (stiffness k_F) on the rig's emulation is stable: 1 + k_F Y_emu(j omega)
    does not wind around 0 (Nyquist; Y_emu itself is stable for k > 0, c > 0)."""
    op = operating_point(case) if op is None else op
    ret = 1.0 + op.k_fam * emulated_admittance(case, _nyquist_grid(case), op, held=False)
    phase = np.unwrap(np.angle(ret))
    return abs(phase[-1] - phase[0]) < math.pi


def _resistance(case: CaseConfig, f: np.ndarray, op: OperatingPoint) -> np.ndarray:
    """Re Z_emu (N s/m), Z = F / (s X) the rig's impedance to a continuous force."""
    return (1.0 / (2j * np.pi * f * emulated_admittance(case, f, op, held=False))).real


def passive(case: CaseConfig, band: tuple[float, float], op: OperatingPoint | None = None) -> bool:
    """Re Z_emu >= 0 over ``band`` (Hz)."""
    op = operating_point(case) if op is None else op
    return bool(np.all(_resistance(case, np.geomspace(band[0], band[1], 400), op) >= 0.0))


def passive_up_to(case: CaseConfig, op: OperatingPoint | None = None) -> float | None:
    """The lowest frequency (Hz, from 0.01 Hz to the Nyquist frequency) at which Re Z_emu < 0:
    the rig renders the load passively below it; None if nowhere below Nyquist."""
    op = operating_point(case) if op is None else op
    f = np.geomspace(0.01, 0.5 * case.controller.rate_hz, 3000)
    active = np.flatnonzero(_resistance(case, f, op) < 0.0)
    return float(f[active[0]]) if len(active) else None


def smallest_damping(case: CaseConfig, accept, c_max: float = 1e4) -> float | None:
    """The smallest c (N s/m, to 0.5 %) for which ``accept(case with that c)`` holds, by bisection
    in log c over [1e-3, c_max] (acceptance is taken to grow with c); None if even c_max fails,
    1e-3 if that already passes."""
    load = case.load

    def at(c: float) -> CaseConfig:
        return with_overrides(case, load={"zeta": c / (2.0 * math.sqrt(load.k * load.m))})

    lo, hi = 1e-3, c_max
    if accept(at(lo)):
        return lo
    if not accept(at(hi)):
        return None
    while hi / lo > 1.005:
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if accept(at(mid)) else (mid, hi)
    return hi
