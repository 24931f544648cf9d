"""Recruitment control of a FAM bundle: a force demand -> a pressure command per motor unit.

docs/model.md §10 and seed Sec. 1.2 (Bryant et al. 2014, Meller et al. 2016, Jenkins et al. 2016):
- ``all``: every MU together at one pressure (no recruitment, the conventional baseline);
- ``orderly``: the fewest MUs, smallest first (Henneman's size principle), at the pressure that
  meets the demand; the next MU is recruited when the active ones would need more than
  ``up`` x supply, and one is released when the rest could do it below ``down`` x supply;
- any class given as ``module:Class`` or ``file.py:Class`` in the scene (loaded as every plug-in
  is: :mod:`famsim.sim.plugins`), built as ``Class(mu_fams, fam_params, supply_pressure)`` and
  offering ``commands(force, eps) -> list of MU pressures`` and ``active``. Snapshots keep a deep
  copy of it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numba import njit

from famsim.config.plugins import build_recruitment
from famsim.physics import fam


class Recruitment(Protocol):
    active: int  # MUs recruited now

    def commands(self, force: float, eps: float) -> list[float]:
        """Pressure command of each MU (Pa) for a bundle force demand (N) at strain eps."""
        ...


PRESSURE_TOL = 2.0 ** -40
"""Resolution of :func:`pressure_for`, a fraction of p_max (0.3 uPa at 300 kPa)."""


@njit(cache=True)
def pressure_for(force: float, n_fams: int, eps: float, prm: np.ndarray, p_max: float) -> float:
    """The pressure at which ``n_fams`` FAMs pull ``force`` at strain eps. Capped at p_max: above
    it the demand cannot be met. F rises with P, so the root stays bracketed; false position with
    the Illinois step (the end that stays has its value halved) converges superlinearly: about 10
    force evaluations (a median of 9-12 on recruitment_arm, at most 27; the kappa model's blend
    has kinks) where bisection to the same :data:`PRESSURE_TOL` took 41. Compiled: it runs several
    times a control tick."""
    if force <= 0.0 or n_fams == 0:
        return 0.0
    lo, f_lo = 0.0, n_fams * fam.fam_force(0.0, eps, prm) - force
    if f_lo >= 0.0:
        return 0.0
    hi, f_hi = p_max, n_fams * fam.fam_force(p_max, eps, prm) - force
    if f_hi <= 0.0:
        return p_max
    tol, side, p = PRESSURE_TOL * p_max, 0, p_max
    for _ in range(100):
        p = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        f = n_fams * fam.fam_force(p, eps, prm) - force
        if f < 0.0:
            lo, f_lo = p, f
            if side < 0:
                f_hi *= 0.5
            side = -1
        elif f > 0.0:
            hi, f_hi = p, f
            if side > 0:
                f_lo *= 0.5
            side = 1
        else:
            return p
        if hi - lo <= tol:
            break
    return p


class AllTogether:
    """No recruitment: every MU at the one pressure that meets the demand."""

    def __init__(self, mu_fams: Sequence[int], prm: np.ndarray, supply: float) -> None:
        self.mu_fams, self.prm, self.supply = list(mu_fams), prm, supply
        self.active = len(self.mu_fams)

    def commands(self, force: float, eps: float) -> list[float]:
        p = pressure_for(force, sum(self.mu_fams), eps, self.prm, self.supply)
        return [p] * len(self.mu_fams)


@njit(cache=True)
def orderly(force: float, eps: float, fams_upto: np.ndarray, active: int, prm: np.ndarray, supply: float,
            up: float, down: float) -> tuple[int, float]:
    """One tick of orderly recruitment: the MUs active after it and their pressure (the rest at
    0). ``fams_upto[k]``: the FAMs of the first k MUs. Compiled: both tick loops call it.

    A pressure the tests already found for the final count is kept, not sought again
    (:func:`pressure_for` is pure, so the same bits)."""
    n = len(fams_upto) - 1
    p, p_of = 0.0, -1  # a pressure found, and the MU count it is for
    while active < n:
        p, p_of = pressure_for(force, fams_upto[active], eps, prm, supply), active
        if not p > up * supply:
            break
        active += 1
    while active > 1:
        q = pressure_for(force, fams_upto[active - 1], eps, prm, supply)
        if not q < down * supply:
            break
        active -= 1
        p, p_of = q, active
    if p_of != active:
        p = pressure_for(force, fams_upto[active], eps, prm, supply)
    return active, p


def fams_upto(mu_fams: Sequence[int]) -> np.ndarray:
    """The FAMs of the first k MUs, for k = 0 .. len(mu_fams)."""
    return np.concatenate(([0], np.cumsum(mu_fams))).astype(np.int64)


class Orderly:
    """Orderly recruitment with hysteresis: the fewest MUs, smallest first, near supply."""

    def __init__(self, mu_fams: Sequence[int], prm: np.ndarray, supply: float,
                 up: float = 0.95, down: float = 0.7) -> None:
        self.mu_fams, self.prm, self.supply = list(mu_fams), prm, supply
        self.upto = fams_upto(self.mu_fams)
        self.up, self.down = up, down
        self.active = 1

    def commands(self, force: float, eps: float) -> list[float]:
        active, p = orderly(force, eps, self.upto, self.active, self.prm, self.supply, self.up, self.down)
        self.active = int(active)
        return [p if j < self.active else 0.0 for j in range(len(self.mu_fams))]


def make(name: str, mu_fams: Sequence[int], prm: np.ndarray, supply: float, source: str = "<config>",
         key: str = "bundle.recruitment") -> Recruitment:
    """The recruitment controller a scene names: ``all``, ``orderly`` or a plug-in class
    (checked with its scene already: :func:`famsim.model.checks.check_case`)."""
    if name == "all":
        return AllTogether(mu_fams, prm, supply)
    if name == "orderly":
        return Orderly(mu_fams, prm, supply)
    return build_recruitment(name, mu_fams, prm, supply, source, key)
