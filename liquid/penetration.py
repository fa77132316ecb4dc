"""Measured liquid-penetration curves: reading them, the power law ``L = a t^b`` (Table 5.6) and the
chapter-6 correction factor ``z`` fitted to them (section 6.3.1).

A curve is a CSV of penetration depth against time whose header carries the units
(``time_s``/``time_min``, ``depth_m``/``depth_mm``/``depth_um``), as a TPI measurement exports it
(section 5.2.2).  :func:`read_curve` refuses a curve it cannot read unambiguously, naming the file,
column and value.

:func:`fit_power_law` fits ``L = a t^b`` by least squares on ``L`` (as a power-law fit to the data of
Table 5.6 does) and gives 95 % intervals from the covariance of the fit.

:func:`calibrate_z` is the thesis's calibration (section 6.3.1: the ``z`` for which the model front
reproduces the measured penetration) restricted to where the model's pore state is known without a DEM
run: while the front is shallower than ``initial_porosity_depth`` (0.25 mm, Appendix A.2.2 script;
section 6.2.2 says 0.2 mm) the wetted porosity is ``eps0`` by the thesis's own rule, and the capillary
radius ``r_c`` is that of the compact's pores at the top.  With both constant, Eq. 6.1-6.3 give
``L = sqrt(z C t)``, linear in ``sqrt(z)``, so the fit is closed-form with an exact interval.  Beyond the
window the pores change as the particles swell; the model's prediction with the fitted ``z`` is compared
with the whole curve (``rmse_whole``) to say how far it follows a curve it was not fitted to.  The model
front grows as ``t^0.5`` at fixed pores, so a measured ``t^0.8`` curve cannot be matched over its whole
length: the whole-curve residual says by how much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import optimize, stats

from params.schema import ParameterError

from .permeability import capillary_pressure, carman_kozeny

TIME_UNITS = {"time_s": 1.0, "time_min": 60.0}
DEPTH_UNITS = {"depth_m": 1.0, "depth_mm": 1e-3, "depth_um": 1e-6}


def read_curve(path) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and depths [m] of a penetration-curve CSV with units in its header.

    Rows with ``t = 0`` are kept only if their depth is 0 (the start).  Raises
    :class:`params.ParameterError` naming the file and the problem: no time or depth column with a unit,
    a non-numeric or negative value, times not strictly increasing, depths decreasing, fewer than three
    points after the start.
    """
    path = Path(path)
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: cannot read the penetration curve ({exc}); allowed: a CSV file") from None
    cols = [str(c).strip() for c in df.columns]
    df.columns = cols
    t_col = [c for c in cols if c in TIME_UNITS]
    l_col = [c for c in cols if c in DEPTH_UNITS]
    allowed = f"one time column ({', '.join(TIME_UNITS)}) and one depth column ({', '.join(DEPTH_UNITS)})"
    if len(t_col) != 1 or len(l_col) != 1:
        raise ParameterError(f"{path}: columns {cols}: no unambiguous time and depth with units; allowed: {allowed}")
    values = {}
    for c in (t_col[0], l_col[0]):
        v = pd.to_numeric(df[c], errors="coerce")
        bad = v.isna() | ~np.isfinite(v.fillna(0.0)) | (v < 0)
        if bad.any():
            k = int(np.flatnonzero(bad.to_numpy())[0])
            raise ParameterError(
                f"{path}: {c}, row {k + 2}: {df[c].iloc[k]!r}: not a finite number >= 0; allowed: numbers >= 0"
            )
        values[c] = v.to_numpy(float)
    t = values[t_col[0]] * TIME_UNITS[t_col[0]]
    depth = values[l_col[0]] * DEPTH_UNITS[l_col[0]]
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise ParameterError(
            f"{path}: {t_col[0]}, row {k + 2}: {values[t_col[0]][k]!r} after {values[t_col[0]][k - 1]!r}: "
            "times not strictly increasing; allowed: increasing times"
        )
    if np.any(np.diff(depth) < 0):
        k = int(np.flatnonzero(np.diff(depth) < 0)[0]) + 1
        raise ParameterError(
            f"{path}: {l_col[0]}, row {k + 2}: {values[l_col[0]][k]!r} after {values[l_col[0]][k - 1]!r}: "
            "depth decreases; allowed: a front that does not recede"
        )
    keep = t > 0
    if np.any((t == 0) & (depth > 0)):
        raise ParameterError(f"{path}: {l_col[0]} at t = 0 is not 0; allowed: depth 0 at the start")
    if keep.sum() < 3:
        raise ParameterError(f"{path}: {int(keep.sum())} points after t = 0; allowed: at least 3")
    return t[keep], depth[keep]


@dataclass(frozen=True)
class PowerLawFit:
    """``L = a t^b`` fitted to a curve; 95 % intervals; ``rmse`` [m] of the fit."""

    a: float
    b: float
    a_interval: tuple[float, float]
    b_interval: tuple[float, float]
    rmse: float
    points: int


def fit_power_law(t, depth, confidence: float = 0.95) -> PowerLawFit:
    """Least-squares ``L = a t^b`` [m, s] with intervals from the fit's covariance (Student t).

    Starts from the straight line of ``log L`` against ``log t``.  The intervals assume independent
    errors of one size along the curve, which is how a TPI depth reading errs.

    Parameters
    ----------
    t, depth : array_like
        Times [s] > 0 and depths [m] > 0.
    confidence : float
        Of the intervals.
    """
    t, depth = np.asarray(t, float), np.asarray(depth, float)
    ok = (t > 0) & (depth > 0)
    if ok.sum() < 3:
        raise ValueError(f"a power law needs at least 3 points with t > 0 and L > 0, got {int(ok.sum())}")
    b0, log_a0 = np.polyfit(np.log(t[ok]), np.log(depth[ok]), 1)
    (a, b), cov = optimize.curve_fit(
        lambda x, a, b: a * x**b, t[ok], depth[ok], p0=(math.exp(log_a0), b0), maxfev=10000
    )
    n = int(ok.sum())
    resid = depth[ok] - a * t[ok] ** b
    q = stats.t.ppf(0.5 + confidence / 2, max(n - 2, 1))
    sa, sb = (math.sqrt(max(cov[i, i], 0.0)) for i in (0, 1))
    return PowerLawFit(
        a=float(a),
        b=float(b),
        a_interval=(float(a - q * sa), float(a + q * sa)),
        b_interval=(float(b - q * sb), float(b + q * sb)),
        rmse=float(np.sqrt(np.mean(resid**2))),
        points=n,
    )


@dataclass(frozen=True)
class ZFit:
    """``z`` of Eq. 6.3 fitted to a measured curve inside the window (see the module docstring)."""

    z: float
    z_interval: tuple[float, float]
    window_depth_m: float
    points_in_window: int
    rmse_window_m: float
    rmse_whole_m: float
    max_depth_m: float

    @property
    def rmse_whole_relative(self) -> float:
        """Whole-curve RMSE of the model with this ``z``, relative to the deepest measured depth."""
        return self.rmse_whole_m / self.max_depth_m


def front_rate(eps0, r_c, r_p0, surface_tension, contact_angle, viscosity) -> float:
    """``C`` [m^2/s] of ``L^2 = z C t``: Eq. 6.1-6.3 with ``eps = eps0`` and a constant ``r_c`` at ``z = 1``."""
    pc = float(capillary_pressure(r_c, surface_tension, contact_angle))
    k1 = float(carman_kozeny(r_p0, eps0, 1.0))
    return 2.0 * pc * k1 / (eps0 * viscosity)


def calibrate_z(
    t,
    depth,
    *,
    eps0,
    r_c,
    r_p0,
    surface_tension,
    contact_angle,
    viscosity,
    window_depth=0.25e-3,
    confidence=0.95,
) -> ZFit:
    """The ``z`` for which the chapter-6 front reproduces the measured curve while ``L <= window_depth``.

    Least squares on ``L`` of ``L = w sqrt(C t)``, ``w = sqrt(z)``: ``w = sum(L sqrt(Ct)) / sum(C t)``,
    with a Student-t interval on ``w`` squared into one on ``z``.

    Parameters
    ----------
    t, depth : array_like
        The measured curve [s], [m].
    eps0 : float
        Initial porosity of the tablet [-].
    r_c : float
        Capillary (pore) radius at the top of the compact [m] (the driver's ``r_c`` at ``L = 0``).
    r_p0 : float
        Mean particle radius [m].
    surface_tension, contact_angle, viscosity : float
        Of the liquid [N/m], [rad], [Pa s] (Table 6.1).
    window_depth : float
        Deepest point used [m] (``front_model.initial_porosity_depth``).
    """
    t, depth = np.asarray(t, float), np.asarray(depth, float)
    c = front_rate(eps0, r_c, r_p0, surface_tension, contact_angle, viscosity)
    # the window ends where the measured front first passes window_depth: choosing points by their own depth
    # would keep a point at the edge only when its error is negative, and bias z low
    past = np.flatnonzero(depth > window_depth)
    inside = (t > 0) & (np.arange(t.size) < (past[0] if past.size else t.size))
    n = int(inside.sum())
    if n < 2:
        raise ValueError(
            f"{n} measured point(s) with L <= {window_depth * 1e3:g} mm: the calibration window needs at least 2"
        )
    x = np.sqrt(c * t[inside])
    w = float(np.sum(depth[inside] * x) / np.sum(x * x))
    resid = depth[inside] - w * x
    s2 = float(np.sum(resid**2)) / (n - 1)
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * math.sqrt(s2 / float(np.sum(x * x)))
    lo = max(w - half, 0.0)
    model_all = w * np.sqrt(c * np.maximum(t, 0.0))
    return ZFit(
        z=w * w,
        z_interval=(lo * lo, (w + half) ** 2),
        window_depth_m=float(window_depth),
        points_in_window=n,
        rmse_window_m=float(np.sqrt(np.mean(resid**2))),
        rmse_whole_m=float(np.sqrt(np.mean((depth - model_all) ** 2))),
        max_depth_m=float(depth.max()),
    )
