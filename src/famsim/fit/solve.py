"""Least squares with MuJoCo's own solver, and what the data say about each estimate.

:func:`least_squares` minimizes ``|r(p)|^2`` over parameters ``p`` within bounds with
``mujoco.minimize.least_squares`` (Levenberg-Marquardt with box bounds). famsim scales each
parameter by its start (``z = p / p0``, so every unknown is about 1 whatever its unit) and
supplies the Jacobian: forward differences of relative step :data:`REL_STEP`, whose columns are
independent rollouts evaluated together (a process pool where there are cores for it).

At the solution, with J the Jacobian (in z), m residuals and n parameters:

- s^2 = |r|^2 / (m - n) is the residual variance (the residuals are scaled by an estimate of the
  measurement noise, so s is about 1 for a model that fits down to the noise);
- Cov(z) = s^2 (J^T J)^-1 (through the SVD of J; a direction whose singular value is below
  :data:`RANK_TOL` of the largest is one the data do not see: infinite variance);
- the 95 % interval is p +- 1.96 sigma_p, the correlation Cov_ij / (sigma_i sigma_j).

A parameter is **unidentified** when its 95 % half-interval exceeds :data:`WIDE` of its
estimate, when it is correlated with another beyond :data:`CORRELATED` (the data move them
together), or when it ends at a bound; its number is then not a measurement.
"""

from __future__ import annotations

import io
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco.minimize as mjmin
import numpy as np

MU_FACTOR = 10**0.5  # the regularizer's step when a trial fails (minimize's own 10**0.1 takes 10x the rollouts)
FTOL = 1e-6  # converged: an accepted step gained less than this fraction of the cost
REL_STEP = 1e-4  # finite-difference step in z (relative to the start): above the rollouts' rounding
RANK_TOL = 1e-9
WIDE = 0.1  # a 95 % half-interval beyond 10 % of the estimate
CORRELATED = 0.95
AT_BOUND = 1e-4  # within this fraction of the range of a bound
Z95 = 1.959963984540054


@dataclass
class FitResult:
    names: list[str]
    start: np.ndarray
    value: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    sigma: np.ndarray  # standard error of each estimate (inf: not seen by the data)
    corr: np.ndarray
    s: float  # residual standard deviation (in noise units)
    cost_start: float
    cost: float
    n_residuals: int
    iterations: int
    evaluations: int
    status: str
    converged: bool
    wall_s: float
    unidentified: dict[str, str] = field(default_factory=dict)  # name -> why

    @property
    def ci95(self) -> np.ndarray:
        return np.stack([self.value - Z95 * self.sigma, self.value + Z95 * self.sigma], axis=1)

    def as_dict(self) -> dict:
        out = {}
        for i, n in enumerate(self.names):
            lo, hi = self.ci95[i]
            out[n] = {"start": float(self.start[i]), "estimate": float(self.value[i]),
                      "sigma": _num(self.sigma[i]), "ci95": [_num(lo), _num(hi)],
                      "bounds": [_num(self.lo[i]), _num(self.hi[i])],
                      "identified": n not in self.unidentified, "why": self.unidentified.get(n)}
        return {"parameters": out, "correlation": [[_num(c) for c in row] for row in self.corr],
                "residual_sigma": self.s, "cost_start": self.cost_start, "cost": self.cost,
                "n_residuals": self.n_residuals, "iterations": self.iterations,
                "evaluations": self.evaluations, "status": self.status, "converged": self.converged,
                "wall_s": self.wall_s}


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


Evaluate = Callable[[list[np.ndarray]], list[np.ndarray]]
"""Residual vectors of several parameter vectors (in the parameters' own units), in order: the
rollouts of one call are independent, so an implementation may run them in parallel."""


def least_squares(evaluate: Evaluate, names: list[str], start: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  max_iter: int = 50, xtol: float = 1e-5, rel_step: float = REL_STEP,
                  progress: Callable[[str], None] | None = None) -> FitResult:
    """Fit ``names`` from ``start`` within [lo, hi] (see the module); ``progress`` gets a line per
    iteration."""
    t0 = time.perf_counter()
    start = np.asarray(start, float)
    scale = start.copy()
    zlo, zhi = np.asarray(lo) / scale, np.asarray(hi) / scale
    zlo, zhi = np.minimum(zlo, zhi), np.maximum(zlo, zhi)  # a negative start flips them
    count = [0]

    def batch(z: np.ndarray) -> np.ndarray:
        cols = [z[:, j] * scale for j in range(z.shape[1])]
        count[0] += len(cols)
        return np.stack([np.asarray(r, float) for r in evaluate(cols)], axis=1)

    r0 = batch(np.ones((len(scale), 1)))[:, 0]
    cost0 = float(r0 @ r0)
    if not math.isfinite(cost0):
        raise FitFailed("the start's rollout did not finish (diverged): start nearer the data")
    # The solver sees the residual scaled to a unit cost at the start, so that its regularizer
    # (absolute, 1e-6 .. 1e8) spans the problem's curvature whatever the data's size.
    unit = 1.0 / math.sqrt(max(cost0, 1e-300))

    def residual(z: np.ndarray) -> np.ndarray:
        return unit * batch(z.reshape(len(scale), -1))

    def jacobian(z: np.ndarray, r: np.ndarray) -> np.ndarray:
        return unit * _jacobian(batch, z.reshape(-1), r.reshape(-1) / unit, zlo, zhi, rel_step)

    last = [cost0]

    def report(trace: list) -> None:
        log = trace[-1]
        y = float(log.objective) * 2.0 / unit**2  # minimize's quadratic norm is |r|^2 / 2
        z = np.asarray(log.candidate).reshape(-1)
        if progress is not None:
            change = 100.0 * (y - last[0]) / last[0] if last[0] else 0.0
            shown = ", ".join(f"{n} {v:.5g}" for n, v in zip(names, z * scale, strict=True))
            progress(f"iter {len(trace) - 1:3d}  cost {y:.6g} ({change:+.2f} %)  "
                     f"{time.perf_counter() - t0:6.1f} s  {shown}")
        last[0] = y
        if len(trace) > 1 and 0.0 <= float(log.reduction) <= FTOL * float(log.objective):
            raise _Stop(z, len(trace))

    out = io.StringIO()
    try:
        z, trace = mjmin.least_squares(np.ones(len(scale)), residual, bounds=[zlo, zhi], jacobian=jacobian,
                                       max_iter=max_iter, xtol=xtol, mu_factor=MU_FACTOR,
                                       verbose=mjmin.Verbosity.FINAL, output=out,
                                       iter_callback=report)
        status, iterations = _status(out.getvalue()), len(trace)
    except _Stop as stop:  # the solver's own stop would first sweep its regularizer up to 1e8
        z, status, iterations = stop.z, "cost change < 1e-6.", stop.iterations
    z = np.asarray(z).reshape(-1)
    r = batch(z.reshape(-1, 1))[:, 0]
    J = _jacobian(batch, z, r, zlo, zhi, rel_step)
    cost = float(r @ r)
    m, n = len(r), len(z)
    s = math.sqrt(cost / max(m - n, 1))
    cov = _covariance(J, s)
    sigma_z = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sigma_z, sigma_z)
    corr = np.where(np.isfinite(corr), corr, np.nan)
    np.fill_diagonal(corr, 1.0)
    value = z * scale
    sigma = sigma_z * np.abs(scale)
    # Converged: the solver stopped on a small step or gradient (or could not reduce further)
    # and a Gauss-Newton step from here would gain less than 0.1 % of the cost.
    gain = _gauss_newton_gain(J, r)
    converged = status in ("norm(dx) < tol.", "norm(gradient) < tol.", "insufficient reduction.",
                           "cost change < 1e-6.") \
        and gain <= 1e-3 * max(cost, 1e-300)
    res = FitResult(list(names), start, value, np.asarray(lo, float), np.asarray(hi, float), sigma, corr, s,
                    cost0, cost, m, iterations, count[0], status.rstrip("."), converged,
                    time.perf_counter() - t0)
    res.unidentified = _unidentified(res)
    return res


class FitFailed(RuntimeError):
    """A fit that could not start or run (the apps say it as one line, exit 1)."""


class _Stop(Exception):
    def __init__(self, z: np.ndarray, iterations: int) -> None:
        super().__init__()
        self.z, self.iterations = z, iterations


def _jacobian(batch: Callable[[np.ndarray], np.ndarray], z: np.ndarray, r: np.ndarray,
              zlo: np.ndarray, zhi: np.ndarray, step: float) -> np.ndarray:
    """Forward differences, stepping inward from a bound: n rollouts in one batch."""
    h = np.where(z + step <= zhi, step, -step) * np.maximum(1.0, np.abs(z))
    pts = z[:, None] + np.diag(h)
    rh = batch(pts)
    J = (rh - r[:, None]) / h[None, :]
    return np.where(np.isfinite(J), J, 0.0)


def _covariance(J: np.ndarray, s: float) -> np.ndarray:
    u, sv, vt = np.linalg.svd(J, full_matrices=False)
    if sv.size == 0 or sv[0] == 0.0:
        return np.full((J.shape[1], J.shape[1]), np.inf)
    seen = sv > RANK_TOL * sv[0]
    inv = np.where(seen, 1.0 / np.where(seen, sv, 1.0) ** 2, 0.0)
    cov = s**2 * (vt.T * inv) @ vt
    for k in np.flatnonzero(~seen):  # a direction the data do not see: its parameters are unknown
        for i in np.flatnonzero(np.abs(vt[k]) > 0.1):
            cov[i, :] = cov[:, i] = np.nan
            cov[i, i] = np.inf
    return cov


def _gauss_newton_gain(J: np.ndarray, r: np.ndarray) -> float:
    step, *_ = np.linalg.lstsq(J, -r, rcond=None)
    return float(r @ r - np.sum((r + J @ step) ** 2))


def _status(text: str) -> str:
    m = re.search(r"Terminated after \d+ iterations: (.*?\.)", text)
    return m.group(1) if m else "unknown"


def _unidentified(res: FitResult) -> dict[str, str]:
    why = {}
    for i, n in enumerate(res.names):
        v, sig = res.value[i], res.sigma[i]
        reasons = []
        if not math.isfinite(sig):
            reasons.append("the data do not depend on it")
        elif Z95 * sig > WIDE * abs(v):
            half = f"{100 * Z95 * sig / abs(v):.3g} %" if v else f"{Z95 * sig:.3g}"  # 0 has no relative one
            reasons.append(f"95 % interval +-{half}")
        partners = [f"{res.names[j]} (r = {res.corr[i, j]:+.3f})" for j in range(len(res.names))
                    if j != i and math.isfinite(res.corr[i, j]) and abs(res.corr[i, j]) > CORRELATED]
        if partners:
            reasons.append("correlated with " + ", ".join(partners))
        span = res.hi[i] - res.lo[i]
        if math.isfinite(span) and min(v - res.lo[i], res.hi[i] - v) <= AT_BOUND * span:
            reasons.append("at a bound")
        if reasons:
            why[n] = "; ".join(reasons)
    return why
