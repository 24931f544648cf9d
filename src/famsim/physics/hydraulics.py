"""Double-acting drive cylinder with a two-stage servovalve (seed eq. 1-11, corrected per docs/model.md §4).

Pure functions in SI units. ``x`` is the rod extension from mid-stroke (= FAM contraction, up),
``v`` its rate. The chamber pressures are carried in the change of variables

    psi = P / E + ln(V(x) / V_mid),   so   psi' = Q / V   and   P = E (psi - ln(V / V_mid)),

which is exact for eq. 5-6 (P' = E/V (Q - V')): the stiff oil column becomes a position-dependent
force that MuJoCo's semi-implicit Euler integrates stably, while psi itself is slow.

Numba-compiled so the MuJoCo callbacks use the same code the tests check.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Layout of a cylinder parameter vector (also the MuJoCo actuator's user data after its kind code).
(
    A_A, A_B, V_A0, V_B0, L_S, X0, E, P_S, P_T, P_R, C_V, DP_LAM,
    OMEGA_V, ZETA_V, U_MAX, F_C, F_S, V_STRIBECK, KV, C_LEAK_IN, C_LEAK_EXT, TAU_F,
) = range(22)  # fmt: skip
N_PARAMS = 22

# Actuation state of the full-order model (the actuator's act vector) and of the reduced one;
# RELIEF is the Stribeck relief force as it lags the sliding velocity (frictional memory).
PSI_A, PSI_B, SPOOL, SPOOL_RATE, RELIEF = range(5)
R_SPOOL, R_SPOOL_RATE, R_RELIEF = range(3)


def piston_areas(bore: float, rod: float) -> tuple[float, float]:
    """A_A = pi D^2 / 4 (cap side), A_B = A_A - pi d^2 / 4 (rod side), m^2."""
    a_a = math.pi * bore**2 / 4.0
    return a_a, a_a - math.pi * rod**2 / 4.0


@njit(cache=True)
def chamber_volumes(x: float, prm) -> tuple[float, float]:
    """Eq. 7-8 corrected: V_A = V_A0 + A_A (x0 + x), V_B = V_B0 + A_B (L_s - x0 - x)."""
    v_a = prm[V_A0] + prm[A_A] * (prm[X0] + x)
    v_b = prm[V_B0] + prm[A_B] * (prm[L_S] - prm[X0] - x)
    return v_a, v_b


@njit(cache=True)
def pressure_from_psi(psi: float, v: float, v_mid: float, e: float) -> float:
    """Unclipped chamber pressure P = E (psi - ln(V / V_mid))."""
    return e * (psi - math.log(v / v_mid))


@njit(cache=True)
def psi_from_pressure(p: float, v: float, v_mid: float, e: float) -> float:
    """Inverse of :func:`pressure_from_psi`: psi = P / E + ln(V / V_mid)."""
    return p / e + math.log(v / v_mid)


@njit(cache=True)
def chamber_pressures(x: float, psi_a: float, psi_b: float, prm) -> tuple[float, float, float, float]:
    """(P_A, P_B, P_A_raw, P_B_raw): pressures clipped to [P_T, P_R] and unclipped.

    Below P_T the chamber cavitates: the unclipped value then measures the void, which inflow
    refills before the pressure rises again.
    """
    v_a, v_b = chamber_volumes(x, prm)
    va_mid, vb_mid = chamber_volumes(0.0, prm)
    pa = pressure_from_psi(psi_a, v_a, va_mid, prm[E])
    pb = pressure_from_psi(psi_b, v_b, vb_mid, prm[E])
    lo, hi = prm[P_T], prm[P_R]
    return min(max(pa, lo), hi), min(max(pb, lo), hi), pa, pb


@njit(cache=True)
def ssqrt(dp: float, dp_lam: float) -> float:
    """Sign-preserving square root of a pressure drop, sqrt(|dp|) sign(dp) for |dp| >> dp_lam.

    dp / (dp^2 + dp_lam^2)^(1/4): smooth and linear (laminar) within about dp_lam of zero, so a
    reversed drop gives reverse flow, never NaN, and dQ/dP stays finite for explicit integration.
    """
    return dp / math.sqrt(math.sqrt(dp * dp + dp_lam * dp_lam))


@njit(cache=True)
def valve_flows(u: float, pa: float, pb: float, prm) -> tuple[float, float]:
    """Servovalve flows into chambers A and B (m^3/s), eq. 9-10 with the u < 0 typo corrected.

    u >= 0: Q_A = c_v u sqrt(P_S - P_A), Q_B = -c_v u sqrt(P_B - P_T)
    u <  0: Q_A = c_v u sqrt(P_A - P_T), Q_B = -c_v u sqrt(P_S - P_B)
    """
    cv, lam = prm[C_V], prm[DP_LAM]
    if u >= 0.0:
        return cv * u * ssqrt(prm[P_S] - pa, lam), -cv * u * ssqrt(pb - prm[P_T], lam)
    return cv * u * ssqrt(pa - prm[P_T], lam), -cv * u * ssqrt(prm[P_S] - pb, lam)


@njit(cache=True)
def leakage_flows(pa: float, pb: float, prm) -> tuple[float, float]:
    """Laminar leakage into chambers A and B (m^3/s): across the piston seal, C_in (P_A - P_B)
    from A to B, and past the rod and cap seals, C_ext P to the outside (gauge)."""
    q_in = prm[C_LEAK_IN] * (pa - pb)
    return -q_in - prm[C_LEAK_EXT] * pa, q_in - prm[C_LEAK_EXT] * pb


@njit(cache=True)
def spool_acceleration(u: float, w: float, u_cmd: float, prm) -> float:
    """Second-order spool: u'' = omega_v^2 (sat(u_cmd) - u) - 2 zeta_v omega_v u'."""
    om = prm[OMEGA_V]
    u_sat = min(max(u_cmd, -prm[U_MAX]), prm[U_MAX])
    return om * om * (u_sat - u) - 2.0 * prm[ZETA_V] * om * w


@njit(cache=True)
def spool_opening(u: float, prm) -> float:
    """Spool position limited by its travel, +-u_max (volts-equivalent)."""
    return min(max(u, -prm[U_MAX]), prm[U_MAX])


@njit(cache=True)
def friction_force(v: float, f_c: float, f_s: float, v_s: float, sigma_v: float) -> float:
    """Stribeck + Coulomb + viscous friction opposing v (N), docs/model.md §4:

    F_f = (F_C + (F_S - F_C) exp(-(v / v_S)^2)) sign(v) + sigma_v v.
    """
    sgn = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    return (f_c + (f_s - f_c) * math.exp(-((v / v_s) ** 2))) * sgn + sigma_v * v


@njit(cache=True)
def stribeck_relief(v: float, prm) -> float:
    """Force along +v that turns MuJoCo's dry friction F_S into the Stribeck curve (N).

    MuJoCo's joint ``frictionloss`` (set to F_S) holds the piston still exactly, without a stiff
    smoothed sign(v); while sliding this term gives back (F_S - F_C)(1 - exp(-(v/v_S)^2)), so that
    frictionloss - relief = (F_C + (F_S - F_C) exp(-(v/v_S)^2)) sign(v). It vanishes as v^2 at
    v = 0, so it is continuous. The viscous part is the joint's (implicit) damping.
    """
    sgn = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    return (prm[F_S] - prm[F_C]) * (1.0 - math.exp(-((v / prm[V_STRIBECK]) ** 2))) * sgn


@njit(cache=True)
def relief_rate(relief: float, v: float, prm) -> float:
    """d/dt of the relief state: it follows :func:`stribeck_relief` through a first-order lag
    tau_F (frictional memory, docs/model.md §4).

    Applied at once, the relief feeds (F_S - F_C)|v| of power into any fast motion that MuJoCo's
    soft friction constraint does not oppose at F_S: the piston's oil column (~700 Hz) then rings
    without end once kicked. Lagged by tau_F >> 1/omega_oil it sees only the sliding velocity."""
    return (stribeck_relief(v, prm) - relief) / prm[TAU_F]


@njit(cache=True)
def hydraulic_force(pa: float, pb: float, prm) -> float:
    """Piston force of the chambers, eq. 11: P_A A_A - P_B A_B (N, + = extension)."""
    return pa * prm[A_A] - pb * prm[A_B]


@njit(cache=True)
def psi_rates(x: float, v: float, psi_a: float, psi_b: float, u: float, prm) -> tuple[float, float]:
    """psi_A' = Q_A / V_A and psi_B' = Q_B / V_B (valve flow plus leakage), with a relief valve at P_R.

    At the relief pressure the chamber cannot be compressed further: psi' is held to the rate
    that keeps P = P_R (d/dt ln V), so relief flow leaves the chamber instead.
    """
    v_a, v_b = chamber_volumes(x, prm)
    pa, pb, pa_raw, pb_raw = chamber_pressures(x, psi_a, psi_b, prm)
    qa, qb = valve_flows(spool_opening(u, prm), pa, pb, prm)
    la, lb = leakage_flows(pa, pb, prm)
    ra, rb = (qa + la) / v_a, (qb + lb) / v_b
    if pa_raw >= prm[P_R]:
        ra = min(ra, prm[A_A] * v / v_a)
    if pb_raw >= prm[P_R]:
        rb = min(rb, -prm[A_B] * v / v_b)
    return ra, rb


@njit(cache=True)
def valve_velocity(u: float, force: float, prm) -> float:
    """Reduced-order model: piston speed with incompressible oil at cylinder force ``force``.

    With Q_A = A_A v, Q_B = -A_B v and P_A A_A - P_B A_B = F, eq. 9-10 solve to
    u >= 0: v = c_v u sqrt((A_A P_S - A_B P_T - F) / (A_A^3 + A_B^3)),
    u <  0: v = c_v u sqrt((F - A_A P_T + A_B P_S) / (A_A^3 + A_B^3)).
    """
    aa, ab = prm[A_A], prm[A_B]
    den = aa**3 + ab**3
    lam = prm[DP_LAM] * aa  # the laminar band, as a force
    if u >= 0.0:
        drive = aa * prm[P_S] - ab * prm[P_T] - force
    else:
        drive = force - aa * prm[P_T] + ab * prm[P_S]
    return prm[C_V] * u * ssqrt(drive, lam) / math.sqrt(den)


@njit(cache=True)
def _signed_quadratic_root(b: float, r: float) -> float:
    """The root s of s |s| + b s = r (b >= 0); the left side is odd and increasing in s."""
    if r >= 0.0:
        return 0.5 * (-b + math.sqrt(b * b + 4.0 * r))
    return 0.5 * (b - math.sqrt(b * b - 4.0 * r))


@njit(cache=True)
def reduced_force(u: float, v: float, prm) -> float:
    """Reduced-order cylinder force (N): incompressible oil, load pressure algebraic.

    The piston speed is held to the valve's incompressible flow by a stiff velocity constraint,
    F = kv (v_valve(u, F) - v), with v_valve of :func:`valve_velocity` (exact signed root here).
    With s the signed root of the drive, F = D - s|s| (u >= 0, D = A_A P_S - A_B P_T) or
    F = D' + s|s| (u < 0, D' = A_A P_T - A_B P_S), and s solves s|s| + kv |alpha| s = r in
    closed form (alpha = c_v u / sqrt(A_A^3 + A_B^3)). u = 0 locks the piston: F = -kv v.
    """
    aa, ab, kv = prm[A_A], prm[A_B], prm[KV]
    alpha = prm[C_V] * u / math.sqrt(aa**3 + ab**3)
    if u >= 0.0:
        d = aa * prm[P_S] - ab * prm[P_T]
        s = _signed_quadratic_root(kv * alpha, d + kv * v)
        return d - s * abs(s)
    d = aa * prm[P_T] - ab * prm[P_S]
    s = _signed_quadratic_root(-kv * alpha, -(d + kv * v))
    return d + s * abs(s)


@njit(cache=True)
def fast_force(u: float, v: float, prm) -> float:
    """Fast-model cylinder force without its stiff damper (N): kv v_valve(u, F), so that
    F = fast_force(u, v) - kv v is :func:`reduced_force` exactly at every state.

    The fast model applies the -kv v term as MuJoCo joint damping (docs/model.md §4.2), which
    Euler integrates implicitly; this is the rest, explicit. Its slope in v, kv g with
    g = dv_valve/dv in [0, 1), is below the damper's, so the velocity's step factor
    (m + h kv g) / (m + h kv) lies in (0, 1) at any step h.
    """
    return reduced_force(u, v, prm) + prm[KV] * v


def rest_pressures(prm: np.ndarray, load_force: float) -> tuple[float, float]:
    """Chamber pressures holding the piston still: P_B = P_S / 2, P_A from force balance.

    ``load_force`` is the net external force on the piston along +x (gravity, FAM tension), so
    P_A A_A - P_B A_B + load_force = 0.
    """
    pb = 0.5 * prm[P_S]
    pa = (pb * prm[A_B] - load_force) / prm[A_A]
    if not prm[P_T] <= pa <= prm[P_R]:
        raise ValueError(f"no rest pressure in [P_T, P_R] holds a load of {load_force:.1f} N")
    return pa, pb


def oil_column_omega(prm: np.ndarray, moving_mass: float) -> float:
    """Highest natural frequency of the piston on its oil columns over the stroke (rad/s).

    k_oil(x) = E (A_A^2 / V_A(x) + A_B^2 / V_B(x)) is largest at an end of the stroke, where
    one chamber is down to its dead volume. Semi-implicit Euler needs h * omega < 2.
    """
    ends = (-prm[X0], prm[L_S] - prm[X0])
    k = max(prm[E] * (prm[A_A] ** 2 / va + prm[A_B] ** 2 / vb)
            for va, vb in (chamber_volumes(x, prm) for x in ends))
    return math.sqrt(k / moving_mass)
