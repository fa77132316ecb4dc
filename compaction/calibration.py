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

Pure functions on curves; the YADE runs are driven by :mod:`compaction.calibrate`.
"""

from __future__ import annotations

import numpy as np

from analysis.curves import minmax_scale, rmse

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
        raise ValueError(f"target porosity {target:.4f} outside the range {eps[0]:.4f}-{eps[-1]:.4f} of the kp grid; widen it")
    return float(np.interp(target, eps, kp))
