"""Fluidic artificial muscle (McKibben) force models (docs/model.md §2).

Three static models, chosen per FAM by a model code in its parameter vector:

- ``ideal``: the ideal McKibben muscle (Gaylord; Tondu 2012), a braid of threads of length B
  wound N turns around a bladder of no thickness: F = P (3 L^2 - B^2) / (4 pi N^2)
  = pi r0^2 P (a (1 - eps)^2 - b), a = 3 / tan^2 theta0, b = 1 / sin^2 theta0;
- ``kappa``: the Meller et al. (2014) model with the kappa corrections as Jenkins et al. (2016)
  and the seed paper use it (eq. 13-15), in the closed form of docs/model.md §2, the blocked-force
  and free-strain fits being parameters; below the fits' threshold the free strain is blended
  continuously to zero;
- ``thick_wall``: the ideal braid over a thick, incompressible neo-Hookean bladder, by virtual
  work: F L0 deps = P dV_fluid - dU_bladder (after Klute and Hannaford 2000).

Every model is continuous in pressure and strain with bounded stiffness. A bladder resists being
shortened: in the ideal model a linear bladder stiffness acts from L0 on, in the kappa model
(whose fits include the bladder up to its free strain) beyond the free strain, and the
thick-walled model has its bladder's own elastic energy. Stretched past L0 a FAM is a rope (the
tendon limit in MuJoCo): its force is held at its L0 value there. On top of any model, optional
hysteresis (strand-on-strand friction of the braid) acts along the FAM as elasto-slide
(Maxwell-slip) elements whose slider positions are actuator states.

SI units: pressure in Pa, force in N, strain dimensionless (positive = contraction). The
functions are numba-compiled so the MuJoCo step callbacks (``famsim.physics.callbacks``) call the
very code that the tests check; they work as plain Python calls too.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

# Latex-bladder curve fits of Meller et al. (2014), eq. 14-15 (P in Pa): the kappa model's defaults.
EPS_FIT_COEFFS = (1.242e-18, -2.167e-12, 1.342e-6, -0.0377)  # P^3, P^2, P, 1
F_FIT_COEFFS = (6.239e-4, -3.479)  # P, 1 (N)

# Model codes (prm[MODEL]); module globals are compile-time constants in the kernels.
MODEL_IDEAL = 1.0
MODEL_KAPPA = 2.0
MODEL_THICK = 3.0
MODELS = {"ideal": MODEL_IDEAL, "kappa": MODEL_KAPPA, "thick_wall": MODEL_THICK}

# Layout of a FAM parameter vector (also the MuJoCo actuator's user data after its kind code).
# R0: outer (braid) radius at rest; R_IN, MU_B: thick-walled bladder's inner radius and shear
# modulus; K_PUSH: ideal/kappa bladder stiffness beyond the free strain; E3..F0: kappa fits;
# P_ROOT, P_TAN: kappa blend (root of the blocked-force fit, tangent point of the free strain);
# HYST_*: hysteresis elements (count, total stiffness, total slip force) and the physics step h.
(MODEL, L0, THETA0, R0, R_IN, MU_B, K_PUSH, E3, E2, E1, E0, F1, F0, P_ROOT, P_TAN,
 HYST_N, HYST_K, HYST_F, STEP) = range(19)  # fmt: skip
N_PARAMS = 19
MAX_HYST = 8  # elasto-slide elements at most


@njit(cache=True)
def tondu_ab(theta0: float) -> tuple[float, float]:
    """Ideal Tondu coefficients: a = 3 / tan(theta0)^2, b = 1 / sin(theta0)^2 (theta0 in rad)."""
    return 3.0 / math.tan(theta0) ** 2, 1.0 / math.sin(theta0) ** 2


@njit(cache=True)
def eps_fit(p: float, c3: float, c2: float, c1: float, c0: float) -> float:
    """Free strain at pressure p, eq. 14: c3 P^3 + c2 P^2 + c1 P + c0."""
    return ((c3 * p + c2) * p + c1) * p + c0


@njit(cache=True)
def f_fit(p: float, c1: float, c0: float) -> float:
    """Blocked force at pressure p, eq. 15: c1 P + c0 (N)."""
    return c1 * p + c0


def _eps_fit_slope(p: float, c3: float, c2: float, c1: float) -> float:
    return (3.0 * c3 * p + 2.0 * c2) * p + c1


def kappa_blend(eps_coeffs, f_coeffs, p_max: float = 1e6) -> tuple[float, float]:
    """(P_root, P_tan) of the kappa model's low-pressure blend (docs/model.md §2).

    The fits disagree near zero: the blocked force (eq. 15) turns positive at P_root (5.6 kPa),
    the free strain (eq. 14) only at 29.5 kPa, where the model would jump from 0 to 14.9 N with
    an unbounded stiffness. Below P_tan the free strain is the tangent line to eq. 14 from
    (P_root, 0), so it rises continuously (C1) from zero where the blocked force does; the
    stiffness F_fit / eps_free then stays bounded. If eq. 14 is already >= 0 at P_root no blend
    is needed (P_tan = P_root). ValueError if the fits cannot give a model up to p_max.
    """
    return _kappa_blend(tuple(map(float, eps_coeffs)), tuple(map(float, f_coeffs)), float(p_max))


@functools.lru_cache(maxsize=64)  # 6 ms a call, and a scene's cases share their FAM
def _kappa_blend(eps_coeffs: tuple, f_coeffs: tuple, p_max: float) -> tuple[float, float]:
    c3, c2, c1, c0 = eps_coeffs
    f1, f0 = f_coeffs
    if f1 <= 0.0:
        raise ValueError("the blocked-force fit must rise with pressure (f_fit[0] > 0)")
    p_root = max(-f0 / f1, 0.0)
    grid = np.linspace(p_root, p_max, 2001)
    if eps_fit(p_root, c3, c2, c1, c0) >= 0.0:
        p_tan = p_root
    else:
        gap = np.array([_eps_fit_slope(p, c3, c2, c1) * (p - p_root) - eps_fit(p, c3, c2, c1, c0) for p in grid])
        k = int(np.argmax(gap < 0.0))
        if k == 0:
            raise ValueError("the free-strain fit has no tangent from the blocked-force root below "
                             f"{p_max:g} Pa")
        lo, hi = grid[k - 1], grid[k]
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            g = _eps_fit_slope(mid, c3, c2, c1) * (mid - p_root) - eps_fit(mid, c3, c2, c1, c0)
            lo, hi = (mid, hi) if g > 0.0 else (lo, mid)
        p_tan = lo
    above = grid[grid > p_tan]
    if np.any([eps_fit(p, c3, c2, c1, c0) <= 0.0 for p in above]):
        raise ValueError(f"the free-strain fit turns non-positive between {p_tan:g} and {p_max:g} Pa")
    return p_root, p_tan


def fam_params(l0: float, theta0: float, *, model: float = MODEL_KAPPA, r0: float = 0.00635,
               r_inner: float = 0.0, bladder_modulus: float = 0.0, bladder_stiffness: float = 0.0,
               eps_coeffs=EPS_FIT_COEFFS, f_coeffs=F_FIT_COEFFS, hyst_elements: int = 0,
               hyst_stiffness: float = 0.0, hyst_force: float = 0.0, step: float = 0.0) -> np.ndarray:
    """Pack one FAM into a parameter vector (see the layout above). ``theta0`` in rad,
    ``bladder_modulus`` is Young's modulus (shear modulus = E / 3 for incompressible rubber)."""
    p = np.zeros(N_PARAMS)
    p[MODEL], p[L0], p[THETA0], p[R0] = model, l0, theta0, r0
    p[R_IN], p[MU_B], p[K_PUSH] = r_inner, bladder_modulus / 3.0, bladder_stiffness
    p[E3:E0 + 1], p[F1:F0 + 1] = eps_coeffs, f_coeffs
    if model == MODEL_KAPPA:
        p[P_ROOT], p[P_TAN] = kappa_blend(eps_coeffs, f_coeffs)
    p[HYST_N], p[HYST_K], p[HYST_F], p[STEP] = hyst_elements, hyst_stiffness, hyst_force, step
    return p


# ----------------------------------------------------------------------------- kappa model


@njit(cache=True)
def kappa_free_strain(p: float, prm) -> float:
    """Free strain of the kappa model: eq. 14 above P_tan, its tangent from (P_root, 0) below."""
    if p <= prm[P_ROOT]:
        return 0.0
    if p >= prm[P_TAN]:
        return eps_fit(p, prm[E3], prm[E2], prm[E1], prm[E0])
    pt = prm[P_TAN]
    slope = (3.0 * prm[E3] * pt + 2.0 * prm[E2]) * pt + prm[E1]
    return slope * (p - prm[P_ROOT])


@njit(cache=True)
def _kappa_eps(p: float, prm) -> float:
    """kappa_eps(P) = (1 - sqrt(b/a)) / eps_free(P); 0 where the FAM cannot pull."""
    a, b = tondu_ab(prm[THETA0])
    e_free = kappa_free_strain(p, prm)
    if e_free <= 0.0 or f_fit(p, prm[F1], prm[F0]) <= 0.0:
        return 0.0
    return (1.0 - math.sqrt(b / a)) / e_free


@njit(cache=True)
def _kappa_force(p: float, eps: float, prm) -> float:
    """F = F_fit(P) (a (1 - kappa_eps eps)^2 - b) / (a - b) for 0 <= eps <= eps_free, else 0.

    This is eq. 13 with kappa_f = F_fit(P) / (pi r0^2 P (a - b)) substituted: free strain
    eps_free(P), blocked force F_fit(P), independent of r0, finite at P = 0."""
    e_free = kappa_free_strain(p, prm)
    f_blocked = f_fit(p, prm[F1], prm[F0])
    if e_free <= 0.0 or f_blocked <= 0.0 or eps >= e_free:  # (the parabola rises again beyond)
        return 0.0
    a, b = tondu_ab(prm[THETA0])
    s = 1.0 - (1.0 - math.sqrt(b / a)) / e_free * eps
    return f_blocked * (a * s * s - b) / (a - b)


@njit(cache=True)
def _kappa_stiffness(p: float, eps: float, prm) -> float:
    if _kappa_force(p, eps, prm) <= 0.0:
        return 0.0
    k_eps = _kappa_eps(p, prm)
    a, b = tondu_ab(prm[THETA0])
    return f_fit(p, prm[F1], prm[F0]) * 2.0 * a * (1.0 - k_eps * eps) * k_eps / ((a - b) * prm[L0])


# ----------------------------------------------------------------------------- ideal model


@njit(cache=True)
def _ideal_force(p: float, eps: float, prm) -> float:
    """pi r0^2 P (a (1 - eps)^2 - b) = P (3 L^2 - B^2) / (4 pi N^2), clipped at F >= 0."""
    if eps >= ideal_free_strain(prm) or p <= 0.0:  # (the parabola rises again beyond)
        return 0.0
    a, b = tondu_ab(prm[THETA0])
    s = 1.0 - eps
    return math.pi * prm[R0] ** 2 * p * (a * s * s - b)


@njit(cache=True)
def ideal_free_strain(prm) -> float:
    """Largest contraction of the ideal braid, 1 - sqrt(b / a) (braid at 54.7 deg), any P > 0."""
    a, b = tondu_ab(prm[THETA0])
    return 1.0 - math.sqrt(b / a)


# ----------------------------------------------------------------------------- thick-walled model


@njit(cache=True)
def _braid_radius2(lam: float, prm) -> float:
    """Outer (braid) radius^2 at axial stretch lam = L / L0, braid thread length constant."""
    c2 = math.cos(prm[THETA0]) ** 2
    return prm[R0] ** 2 * (1.0 - lam * lam * c2) / (1.0 - c2)


@njit(cache=True)
def bladder_energy_rate(lam: float, prm) -> float:
    """dU/dlam / L0 (N) of an incompressible neo-Hookean tube (shear modulus mu, rest radii A, B)
    whose outer surface follows the braid and whose length is lam L0.

    The wall keeps its volume, so its inner radius a has a^2 = R^2 - (B^2 - A^2) / lam, and
    integrating W = mu/2 (l_r^2 + l_t^2 + l_z^2 - 3) over the wall in closed form gives
    U = pi L0 mu I / 2, I = W0 (2/lam + lam^2 - 3) + (R^2 - B^2/lam) ln(B^2 a^2 / (A^2 R^2)),
    W0 = B^2 - A^2 (docs/model.md §2). This is pi mu / 2 dI/dlam."""
    big, small = prm[R0], prm[R_IN]
    w0 = big * big - small * small
    c2 = math.cos(prm[THETA0]) ** 2
    r2 = _braid_radius2(lam, prm)
    a2 = r2 - w0 / lam
    dr2 = -2.0 * lam * big * big * c2 / (1.0 - c2)
    coef = r2 - big * big / lam
    log_term = math.log(big * big * a2 / (small * small * r2))
    d_i = (w0 * (2.0 * lam - 2.0 / (lam * lam)) + (dr2 + big * big / (lam * lam)) * log_term
           + coef * ((dr2 + w0 / (lam * lam)) / a2 - dr2 / r2))
    return 0.5 * math.pi * prm[MU_B] * d_i


@njit(cache=True)
def _thick_force(p: float, eps: float, prm) -> float:
    """F = P dV_fluid / (L0 deps) - dU / (L0 deps): with an incompressible wall the fluid volume
    is the braid's volume less the constant wall volume, so the pressure term is the ideal one
    on the outer radius (clipped at >= 0: a braid cannot be pushed by pressure); the bladder's
    strain energy takes away from it, and pushes back at P = 0 when the FAM is shortened."""
    return _ideal_force(p, eps, prm) + bladder_energy_rate(1.0 - eps, prm)


# ----------------------------------------------------------------------------- dispatch


@njit(cache=True)
def push_start(p: float, prm) -> float:
    """Strain beyond which the bladder stiffness K_PUSH pushes back: the kappa model's free
    strain (its fits include the bladder up to there), 0 for the ideal model (which has none)."""
    if prm[MODEL] == MODEL_KAPPA:
        return kappa_free_strain(p, prm)
    return 0.0


@njit(cache=True)
def fam_force(p: float, eps: float, prm) -> float:
    """FAM tensile force F(P, eps) in N of the model prm[MODEL] (docs/model.md §2), without
    hysteresis. Negative (a push) only where the bladder resists being shortened."""
    e = eps if eps > 0.0 else 0.0  # stretched past L0: the rope; the model holds its L0 value
    if prm[MODEL] == MODEL_THICK:
        return _thick_force(p, e, prm)
    if prm[MODEL] == MODEL_KAPPA:
        f = _kappa_force(p, e, prm)
    else:
        f = _ideal_force(p, e, prm)
    beyond = e - push_start(p, prm)
    return f - prm[K_PUSH] * prm[L0] * beyond if beyond > 0.0 else f


@njit(cache=True)
def fam_stiffness(p: float, eps: float, prm) -> float:
    """Axial stiffness k_F = -dF/dx = -(dF/deps) / L0 in N/m at (P, eps) (0 stretched past L0,
    where the rope takes over)."""
    if eps < 0.0:
        return 0.0
    if prm[MODEL] == MODEL_THICK:
        h = 1e-7
        lo = eps - h if eps > h else 0.0
        return -(fam_force(p, eps + h, prm) - fam_force(p, lo, prm)) / ((eps + h - lo) * prm[L0])
    push = prm[K_PUSH] if eps > push_start(p, prm) else 0.0
    if prm[MODEL] == MODEL_KAPPA:
        return _kappa_stiffness(p, eps, prm) + push
    if _ideal_force(p, eps, prm) <= 0.0:
        return push
    a, _ = tondu_ab(prm[THETA0])
    return math.pi * prm[R0] ** 2 * p * 2.0 * a * (1.0 - eps) / prm[L0] + push


# ----------------------------------------------------------------------------- fluid volume


@njit(cache=True)
def fluid_volume(eps: float, prm) -> float:
    """Fluid volume inside the FAM at contraction eps (m^3), braid thread length constant.

    With threads of length B = L0 / cos(theta0): L = L0 (1 - eps) = B cos(theta), the radius goes
    with sin(theta), so the braid encloses pi r0^2 L0 (1 - eps) sin^2(theta) / sin^2(theta0); the
    thick-walled bladder's own (constant) volume pi L0 (r0^2 - r_in^2) is not fluid."""
    cos_t = (1.0 - eps) * math.cos(prm[THETA0])
    v = math.pi * prm[R0] ** 2 * prm[L0] * (1.0 - eps) * (1.0 - cos_t * cos_t) / math.sin(prm[THETA0]) ** 2
    if prm[MODEL] == MODEL_THICK:
        v -= math.pi * prm[L0] * (prm[R0] ** 2 - prm[R_IN] ** 2)
    return v


@njit(cache=True)
def fluid_volume_rate(eps: float, eps_rate: float, prm) -> float:
    """dV/dt = dV/deps * eps' (m^3/s), from :func:`fluid_volume` (the wall volume is constant)."""
    c0 = math.cos(prm[THETA0])
    c = (1.0 - eps) * c0
    # V = k (1 - eps)(1 - c^2), dc/deps = -c0: dV/deps = k (-(1 - c^2) + (1 - eps) 2 c c0)
    k = math.pi * prm[R0] ** 2 * prm[L0] / math.sin(prm[THETA0]) ** 2
    return k * (-(1.0 - c * c) + (1.0 - eps) * 2.0 * c * c0) * eps_rate


# ----------------------------------------------------------------------------- hysteresis


@njit(cache=True)
def _element(i: int, prm) -> tuple[float, float]:
    """(stiffness, elastic range) of elasto-slide element i of n: stiffness k/n each, ranges
    delta_i = (i + 1) delta_1, so the slip forces sum to the band F_h: delta_1 = 2 F_h / (k (n+1))."""
    n = prm[HYST_N]
    k = prm[HYST_K] / n
    return k, (i + 1.0) * 2.0 * prm[HYST_F] / (prm[HYST_K] * (n + 1.0))


@njit(cache=True)
def hysteresis_force(x: float, sliders, prm) -> float:
    """Tension added by the braid's friction (N) at FAM contraction x = L0 eps, given the slider
    positions: each element pulls -k_i clip(x - s_i, -delta_i, delta_i), resisting the motion."""
    f = 0.0
    for i in range(int(prm[HYST_N])):
        k, delta = _element(i, prm)
        f -= k * min(max(x - sliders[i], -delta), delta)
    return f


@njit(cache=True)
def hysteresis_rates(x: float, sliders, prm, out) -> None:
    """Write d/dt of the sliders and of the dissipated energy into out[0..n].

    A slider moves only when its element is stretched past its range, at the rate that puts it
    back on the range's edge in one physics step (excess / h): under MuJoCo's Euler step the
    element then slips at exactly its slip force, and the force stays a function of position
    (stable, like the chamber pressures). The dissipation rate is sum of f_i s_i'."""
    n = int(prm[HYST_N])
    w = 0.0
    for i in range(n):
        k, delta = _element(i, prm)
        z = x - sliders[i]
        zc = min(max(z, -delta), delta)
        rate = (z - zc) / prm[STEP]
        out[i] = rate
        w += k * zc * rate
    out[n] = w


@njit(cache=True)
def fam_tension(p: float, x: float, sliders, prm) -> float:
    """The FAM's tension on its load (N) at pressure p and contraction x = L0 eps: its model's
    force plus, when it has elements, its hysteresis (``sliders``: their positions)."""
    f = fam_force(p, x / prm[L0], prm)
    if prm[HYST_N] > 0.0:
        f += hysteresis_force(x, sliders, prm)
    return f


def hysteresis_states(prm: np.ndarray) -> int:
    """Extra actuator states of a FAM's hysteresis: its sliders and the energy it dissipated."""
    n = int(prm[HYST_N])
    return n + 1 if n > 0 else 0
