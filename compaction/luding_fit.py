"""Calibration of the Luding stiffnesses ``k1`` and ``kp`` (thesis section 5.2.3, after Gao et al. 2021).

1. ``k1`` controls the curvature of the loading branch.  Because spherical
   DEM particles pack differently from real powder, the initial porosities
   differ; both loading profiles are therefore min-max scaled to [0, 1] and
   compared by RMSE on a common abscissa (pressure, or time normalised over
   the loading stage).  The ``k1`` of the grid with the smallest RMSE wins
   (refined by a parabola through the best point and its neighbours in
   ``log k1``).
2. ``kp`` sets the elastic recovery on unloading and so the final porosity: with
   ``k1`` fixed, runs over a grid of ``kp`` give the final porosity, and ``kp``
   is interpolated where it equals the target.

3. All points at once (:func:`porosity_misfit`): the porosity inside the tablet at several
   (formulation, pressure) points, one parameter set for all; searched on a designed grid refined
   by response surfaces (:class:`ResponseSurface`, :func:`propose`).

Pure functions; the YADE runs are driven by :mod:`campaigns.calibrate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from measures.curves import minmax_scale, rmse

ABSCISSAE = ("pressure", "time")


def loading_branch(curve, abscissa="pressure", porosity="porosity", x_col=None):
    """The loading part of a compression profile: samples up to the peak pressure.

    Parameters
    ----------
    curve : pandas.DataFrame
        Columns ``pressure_Pa`` (and ``time_s`` for ``abscissa="time"``) and the porosity column.
    abscissa : {"pressure", "time"}
        What to compare on.
    porosity : str
        Name of the porosity column.

    Returns
    -------
    x, eps : ndarray
        Abscissa (pressure [Pa] or time normalised to [0, 1] over the loading) and porosity [-],
        restricted to finite samples and to increasing pressure.
    """
    if abscissa not in ABSCISSAE:
        raise ValueError(f"abscissa must be one of {ABSCISSAE}, got {abscissa!r}")
    p = curve["pressure_Pa"].to_numpy(float)
    eps = curve[porosity].to_numpy(float)
    peak = int(np.nanargmax(p))
    p, eps = p[: peak + 1], eps[: peak + 1]
    if abscissa == "time":
        t = curve["time_s"].to_numpy(float)[: peak + 1]
        keep = np.isfinite(eps) & np.isfinite(t)
        t, eps = t[keep], eps[keep]
        return (t - t[0]) / (t[-1] - t[0]), eps
    keep = np.isfinite(eps) & np.isfinite(p) & (p > 0)
    p, eps = p[keep], eps[keep]
    # keep a strictly increasing pressure record (drop unloading jitter before the peak)
    order = np.maximum.accumulate(p)
    inc = np.concatenate([[True], p[1:] > order[:-1]])
    return p[inc], eps[inc]


def scaled_loading_rmse(sim, exp, abscissa="pressure", n=100):
    """RMSE between min-max scaled loading profiles on their common abscissa range.

    Parameters
    ----------
    sim, exp : tuple of ndarray
        ``(x, porosity)`` of the simulated and experimental loading branches
        (:func:`loading_branch`).
    abscissa : {"pressure", "time"}
        Pressure is compared on a log grid (the profiles span decades).
    n : int
        Grid points.

    Returns
    -------
    float
        RMSE of the scaled porosities [-].
    """
    xs, es = sim
    xe, ee = exp
    lo, hi = max(xs.min(), xe.min()), min(xs.max(), xe.max())
    if not hi > lo:
        raise ValueError("the simulated and experimental loading profiles do not overlap")
    grid = np.geomspace(lo, hi, n) if abscissa == "pressure" and lo > 0 else np.linspace(lo, hi, n)
    a = np.interp(grid, xs, minmax_scale(es))
    b = np.interp(grid, xe, minmax_scale(ee))
    return rmse(a, b)


def best_k1(k1_values, rmses):
    """``k1`` minimising the RMSE; parabolic refinement in ``log k1`` around the grid minimum.

    Returns
    -------
    k1_best : float
        Refined optimum [N/m] (the grid point itself at the grid's ends).
    k1_grid : float
        The best grid point [N/m].
    """
    k = np.asarray(k1_values, float)
    r = np.asarray(rmses, float)
    order = np.argsort(k)
    k, r = k[order], r[order]
    i = int(np.nanargmin(r))
    if 0 < i < len(k) - 1:
        x = np.log(k[i - 1 : i + 2])
        y = r[i - 1 : i + 2]
        c2, c1, _ = np.polyfit(x, y, 2)
        if c2 > 0:
            x_opt = float(np.clip(-c1 / (2 * c2), x[0], x[-1]))
            return float(np.exp(x_opt)), float(k[i])
    return float(k[i]), float(k[i])


def kp_for_porosity(kp_values, final_porosities, target):
    """``kp`` at which the final porosity equals ``target`` (linear interpolation on the grid).

    Raises if the target lies outside the grid's range of final porosities.
    """
    kp = np.asarray(kp_values, float)
    eps = np.asarray(final_porosities, float)
    order = np.argsort(eps)
    eps, kp = eps[order], kp[order]
    if not eps[0] <= target <= eps[-1]:
        raise ValueError(
            f"target porosity {target:.4f} outside the range {eps[0]:.4f}-{eps[-1]:.4f} of the kp grid; widen it"
        )
    return float(np.interp(target, eps, kp))


# --------------------------------------------------------------------------- porosity fit (all points at once)
#
# The second calibration fits the Luding parameters to the porosity *inside the tablet* at several
# (formulation, pressure) points at once: the objective is the sum over the points of the squared
# difference between simulated and experimental porosity.  Compactions are expensive and their
# porosities carry packing noise, so the search is a designed grid followed by response-surface
# refinement: a quadratic surface per point in the (scaled) parameters, the objective minimised on
# the surfaces, the proposed set simulated and added, until a proposal repeats a simulated set.


@dataclass(frozen=True)
class Dimension:
    """One searched freedom: ``name`` (a compaction parameter or ``kp_over_k1``), bounds, log scale."""

    name: str
    lo: float
    hi: float
    log: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi):
            raise ValueError(f"{self.name}: bounds must be finite with lo < hi, got [{self.lo}, {self.hi}]")
        if self.log and self.lo <= 0:
            raise ValueError(f"{self.name}: a log-scaled freedom needs lo > 0, got {self.lo}")

    def to_unit(self, v):
        v = np.asarray(v, float)
        if self.log:
            return (np.log(v) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def from_unit(self, u):
        u = np.asarray(u, float)
        if self.log:
            return np.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


def parse_space(text: str) -> tuple[list[Dimension], dict]:
    """``"k1=8e3:4e4:log,phi_f=0.25:0.999,kp_over_k1=14"`` -> searched dimensions and fixed values.

    ``name=lo:hi`` (linear), ``name=lo:hi:log`` or ``name=value`` (held fixed).
    """
    dims, fixed = [], {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, spec = item.partition("=")
        if not sep or not name:
            raise ValueError(f"bad freedom {item!r}: expected name=lo:hi[:log] or name=value")
        parts = spec.split(":")
        try:
            if len(parts) == 1:
                fixed[name] = float(parts[0])
            elif len(parts) in (2, 3) and (len(parts) == 2 or parts[2] == "log"):
                dims.append(Dimension(name, float(parts[0]), float(parts[1]), log=len(parts) == 3))
            else:
                raise ValueError
        except ValueError as exc:
            raise ValueError(f"bad freedom {item!r}: expected name=lo:hi[:log] or name=value ({exc})") from None
    if not dims:
        raise ValueError(f"no freedom to search in {text!r}")
    return dims, fixed


def full_factorial(dims, levels: int) -> np.ndarray:
    """All combinations of ``levels`` equally spaced levels (in the scaled space) per dimension:
    (levels^d, d) in [0, 1]."""
    if levels < 2:
        raise ValueError(f"levels must be >= 2, got {levels}")
    axes = [np.linspace(0.0, 1.0, levels)] * len(dims)
    return np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(dims), -1).T


def _quadratic_terms(u):
    u = np.atleast_2d(np.asarray(u, float))
    n, d = u.shape
    cols = [np.ones(n)] + [u[:, i] for i in range(d)]
    cols += [u[:, i] * u[:, j] for i in range(d) for j in range(i, d)]
    return np.column_stack(cols)


@dataclass(frozen=True)
class ResponseSurface:
    """Least-squares polynomial (quadratic where the data allow, else linear) of one point's porosity.

    ``coef`` multiplies ``[1, u_i, u_i u_j (i <= j)]`` (or ``[1, u_i]``) of the scaled parameters ``u``.
    """

    coef: np.ndarray
    quadratic: bool

    @classmethod
    def fit(cls, u, y, ridge: float = 1e-6, weights=None) -> "ResponseSurface":
        """Fit to samples ``y`` at scaled parameters ``u`` (non-finite ``y`` ignored).

        ``weights`` (one per sample, optional) make it a local fit, e.g. :func:`local_weights`
        around the best set so far: the response need not be quadratic over the whole box.
        """
        u = np.atleast_2d(np.asarray(u, float))
        y = np.asarray(y, float)
        w = np.ones(len(y)) if weights is None else np.asarray(weights, float)
        keep = np.isfinite(y) & (w > 0)
        u, y, w = u[keep], y[keep], w[keep]
        d = u.shape[1]
        quadratic = len(y) >= 1 + d + d * (d + 1) // 2 + 1  # one spare equation beyond the terms
        a = _quadratic_terms(u) if quadratic else np.column_stack([np.ones(len(y)), u])
        if len(y) < a.shape[1]:
            raise ValueError(f"{len(y)} finite samples cannot fit {a.shape[1]} terms")
        aw = a * w[:, None]
        coef = np.linalg.solve(aw.T @ a + ridge * np.eye(a.shape[1]), aw.T @ y)
        return cls(coef, quadratic)

    def __call__(self, u) -> np.ndarray:
        u = np.atleast_2d(np.asarray(u, float))
        a = _quadratic_terms(u) if self.quadratic else np.column_stack([np.ones(len(u)), u])
        return a @ self.coef


def local_weights(u, centre, bandwidth: float = 0.35, floor: float = 0.02) -> np.ndarray:
    """Gaussian weights ``exp(-|u - centre|^2 / (2 h^2))`` (at least ``floor``) of scaled parameter sets
    around ``centre``."""
    u = np.atleast_2d(np.asarray(u, float))
    d2 = np.sum((u - np.asarray(centre, float)) ** 2, axis=1)
    return np.maximum(np.exp(-d2 / (2.0 * bandwidth**2)), floor)


def porosity_misfit(simulated, target, offset=None) -> dict:
    """Objective of the porosity fit over all points at once.

    Parameters
    ----------
    simulated, target : array_like
        Porosity inside the tablet [-] per point, simulated and experimental.
    offset : array_like, optional
        Added to ``simulated`` (the per-point difference reference scale minus search scale).

    Returns
    -------
    dict
        ``sse_pp2`` (sum of squared differences, percentage points squared; the objective),
        ``rms_pp``, ``max_abs_pp`` and ``diff_pp`` (per point, simulated - target).
    """
    s = np.asarray(simulated, float) + (0.0 if offset is None else np.asarray(offset, float))
    diff = 100.0 * (s - np.asarray(target, float))
    return {
        "sse_pp2": float(np.sum(diff**2)),
        "rms_pp": float(np.sqrt(np.mean(diff**2))),
        "max_abs_pp": float(np.max(np.abs(diff))),
        "diff_pp": diff,
    }


def propose(surfaces, target, u_known, offset=None, min_distance: float = 0.04, starts: int = 24, seed: int = 0):
    """The scaled parameter set minimising the surfaces' objective in [0, 1]^d, and its predicted objective.

    Multi-start L-BFGS-B.  Returns ``(u, sse_pp2)``, or ``(None, sse)`` when the minimum lies within
    ``min_distance`` of an already simulated set (``u_known``): the search has converged there.
    """
    from scipy.optimize import minimize

    target = np.asarray(target, float)
    off = np.zeros_like(target) if offset is None else np.asarray(offset, float)
    u_known = np.atleast_2d(np.asarray(u_known, float))
    d = u_known.shape[1]

    def f(u):
        s = np.array([float(srf(u)[0]) for srf in surfaces])
        return float(np.sum((100.0 * (s + off - target)) ** 2))

    rng = np.random.default_rng(seed)
    x0s = np.vstack([u_known, rng.random((starts, d))])
    best = None
    for x0 in x0s:
        res = minimize(f, x0, method="L-BFGS-B", bounds=[(0.0, 1.0)] * d)
        if best is None or res.fun < best.fun:
            best = res
    u = np.clip(best.x, 0.0, 1.0)
    if np.min(np.linalg.norm(u_known - u, axis=1)) < min_distance:
        return None, float(best.fun)
    return u, float(best.fun)
