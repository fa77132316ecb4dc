"""Target porosity -> compaction pressure: the Heckel prior and the safeguarded secant search (pure).

Used by the DoE (``doe.pressure``, which adds the formulation families of the prior) and by
``python -m tablet`` for a formulation file that gives a target porosity instead of a pressure.

Choice
------
A DoE point asks for an initial porosity ``eps0``; ``compact.py`` takes a pressure.
Two pieces are combined:

1. **A Heckel relation as the prior**, ``ln(1/eps) = k P + A`` (Heckel 1961, the usual
   pressure-porosity relation of pharmaceutical powders), fitted per formulation family
   to measured DEM compactions (a CSV: ``formulation, pressure_MPa,
   simulated_porosity_pct[, particles]``; by default ``docs/validation/compaction.csv``).
   Pure PH101 gets its own ``k`` and ``A`` (with three or more pressures: the Heckel line
   through the two measured pressures bracketing the target, since the data bend in
   Heckel coordinates; else a least-squares fit); a PH101/CCS formulation with two or more
   pressures the same, with one measured pressure PH101's slope ``k`` and its own
   intercept ``A`` through its point; a formulation without data uses PH101's relation.
   Where the CSV has a formulation at several scales, the rows whose particle count is
   closest to the DoE's tablet are used.
2. **A safeguarded secant search on the point's own compactions** (``method =
   "search"``, the default): the first compaction runs at the prior's pressure; the second
   shifts the prior's intercept through the first result (same ``k``); later ones are
   secant steps in ``(P, ln 1/eps)`` inside the bracket found so far, falling back to
   geometric bisection when a step leaves the bracket.  The search stops when the porosity
   is within ``tolerance`` (default 0.5 percentage points) of the target or after
   ``max_compactions``; the compaction closest to the target becomes the point's tablet,
   so nothing is compacted twice.  ``method = "relation"`` runs the prior's pressure once.

Why: the porosity at a pressure depends on the tablet scale (the wall zone of a
200-sphere die is most of it), so a relation fitted at one scale is only a starting
point at another; ``ln(1/eps)`` is close to linear in ``P`` over 100-400 MPa at every
scale measured here, so the secant converges in one or two extra compactions.
The accuracies measured are in ``docs/doe.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HeckelRelation:
    """``ln(1/eps) = k P + A``.

    Attributes
    ----------
    k : float
        Slope [1/Pa].
    A : float
        Intercept [-].
    source : str
        What it was fitted to.
    """

    k: float
    A: float
    source: str = ""

    def porosity(self, pressure):
        """Porosity [-] at ``pressure`` [Pa]."""
        return np.exp(-(self.k * np.asarray(pressure, float) + self.A))

    def pressure_for(self, porosity):
        """Pressure [Pa] that gives ``porosity`` [-] (may be <= 0 outside the fitted range)."""
        eps = np.asarray(porosity, float)
        if np.any((eps <= 0) | (eps >= 1)):
            raise ValueError(f"porosity must lie in (0, 1), got {porosity!r}")
        return (np.log(1.0 / eps) - self.A) / self.k


def fit_heckel(pressure, porosity, source: str = "") -> HeckelRelation:
    """Least-squares Heckel fit.

    Parameters
    ----------
    pressure : array_like
        Pressures [Pa], at least two distinct values.
    porosity : array_like
        Porosities [-] in (0, 1).
    """
    p = np.asarray(pressure, float)
    e = np.asarray(porosity, float)
    if p.size < 2 or np.unique(p).size < 2:
        raise ValueError("a Heckel fit needs at least two distinct pressures")
    if np.any((e <= 0) | (e >= 1)):
        raise ValueError(f"porosities must lie in (0, 1), got {e!r}")
    k, a = np.polyfit(p, np.log(1.0 / e), 1)
    if not k > 0:
        raise ValueError(f"porosity does not fall with pressure in these data (k = {k:.3g} 1/Pa)")
    return HeckelRelation(float(k), float(a), source)


def read_prior(path) -> "pd.DataFrame":  # noqa: F821
    """The prior CSV as a frame with ``formulation, pressure_Pa, porosity`` (and ``particles`` if given)."""
    import pandas as pd

    df = pd.read_csv(path)
    need = {"formulation", "pressure_MPa", "simulated_porosity_pct"}
    if not need <= set(df.columns):
        raise ValueError(f"{path}: the pressure prior needs columns {sorted(need)}")
    out = pd.DataFrame(
        {
            "formulation": df.formulation,
            "pressure_Pa": df.pressure_MPa * 1e6,
            "porosity": df.simulated_porosity_pct / 100,
        }
    )
    if "particles" in df:
        out["particles"] = df.particles
    return out


def local_or_global(p, e, label: str, target: float | None) -> HeckelRelation:
    """Heckel line through the two measured pressures that bracket ``target``, else the least-squares fit."""
    g = pd_groupby_mean(p, e)
    if target is not None and len(g) >= 3:
        y_t = math.log(1.0 / target)
        ys = np.log(1.0 / g[:, 1])
        for i in range(len(g) - 1):
            if ys[i] <= y_t <= ys[i + 1] and ys[i + 1] > ys[i]:
                k = (ys[i + 1] - ys[i]) / (g[i + 1, 0] - g[i, 0])
                return HeckelRelation(
                    float(k),
                    float(ys[i] - k * g[i, 0]),
                    f"{label}: Heckel line through {g[i, 0] / 1e6:.0f} and {g[i + 1, 0] / 1e6:.0f} MPa",
                )
    return fit_heckel(g[:, 0], g[:, 1], f"{label}: Heckel least-squares fit ({len(g)} pressures)")


def pd_groupby_mean(p, e) -> np.ndarray:
    """``(pressure, mean porosity)`` rows sorted by pressure (repeats averaged)."""
    p = np.asarray(p, float)
    e = np.asarray(e, float)
    ps = np.unique(p)
    return np.array([[q, float(np.mean(e[p == q]))] for q in ps])


@dataclass(frozen=True)
class SearchStep:
    """Outcome of :func:`next_pressure`: the next pressure to try, or the decision."""

    pressure: float | None
    done: bool
    status: str  # "try", "converged", "max_compactions", "stalled"
    best: int | None = None  # index into the history of the accepted compaction


def next_pressure(
    history, target: float, relation: HeckelRelation, tolerance: float, bounds, max_compactions: int
) -> SearchStep:
    """Next compaction pressure of the search (see the module docstring).

    Parameters
    ----------
    history : sequence of (pressure [Pa], porosity [-])
        Compactions done so far for this point, in order.
    target : float
        Target porosity [-].
    relation : HeckelRelation
        The prior.
    tolerance : float
        Accepted absolute porosity error [-].
    bounds : (float, float)
        Allowed pressures [Pa].
    max_compactions : int
        Compactions allowed per point.

    Returns
    -------
    SearchStep
    """
    lo_b, hi_b = bounds
    y_t = math.log(1.0 / target)
    hist = [(float(p), float(e)) for p, e in history]
    if hist:
        best = int(np.argmin([abs(e - target) for _, e in hist]))
        if abs(hist[best][1] - target) <= tolerance:
            return SearchStep(None, True, "converged", best)
        if len(hist) >= max_compactions:
            return SearchStep(None, True, "max_compactions", best)
    else:
        best = None

    def clip(p):
        return float(min(max(p, lo_b), hi_b))

    if not hist:
        return SearchStep(clip(float(relation.pressure_for(target))), False, "try")
    ys = [(p, math.log(1.0 / e)) for p, e in hist]
    if len(hist) == 1:
        p1, y1 = ys[0]
        p = p1 + (y_t - y1) / relation.k
    else:
        below = [(p, y) for p, y in ys if y < y_t]  # too porous: need more pressure
        above = [(p, y) for p, y in ys if y > y_t]  # too dense: need less
        if below and above:
            pl, yl = max(below)
            ph, yh = min(above)
            if pl < ph and yh > yl:
                p = pl + (y_t - yl) * (ph - pl) / (yh - yl)
                if not (pl < p < ph) or min(p - pl, ph - p) < 0.05 * (ph - pl):
                    p = math.sqrt(pl * ph)
            else:  # noisy, non-monotone data: bisect between the nearest pair
                p = math.sqrt(pl * ph)
        else:
            (pa, ya), (pb, yb) = ys[-2], ys[-1]
            slope = (yb - ya) / (pb - pa) if pb != pa else 0.0
            if not slope > 0:
                slope = relation.k
            p = pb + (y_t - yb) / slope
            # do not extrapolate further than doubling / halving the pressure in one step
            p = min(max(p, 0.5 * pb), 2.0 * pb)
    p = clip(p)
    if any(abs(p - q) <= 0.005 * q for q, _ in hist):
        return SearchStep(None, True, "stalled", best)
    return SearchStep(p, False, "try")
