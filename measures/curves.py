"""Normalised swelling curves and their comparison (thesis Eq. 5.14, Figures 5.7 / 6.9).

Experimental and DEM tablets differ in thickness ``H0``; the thesis compares
them by normalising time, ``T* = t D / H0^2`` (Eq. 5.14, after Sweijen et al.
2017a), and dividing each swelling curve by its maximum.
"""

from __future__ import annotations

import numpy as np


def normalised_time(t, diffusivity, h0):
    """``T* = t D / H0^2`` (Eq. 5.14).

    Parameters
    ----------
    t : array_like
        Time [s].
    diffusivity : float
        Diffusion coefficient ``D`` used for the normalisation [m^2/s]
        (the thesis uses the main component's, PH101).
    h0 : float
        Initial tablet thickness [m].

    Returns
    -------
    ndarray
        ``T*`` [-].
    """
    if not (diffusivity > 0 and h0 > 0):
        raise ValueError(f"diffusivity and h0 must be > 0, got {diffusivity!r}, {h0!r}")
    return np.asarray(t, float) * diffusivity / h0**2


def normalised_swelling(swelling):
    """Swelling divided by its maximum (Figure 5.7) [-].

    Parameters
    ----------
    swelling : array_like
        Swelling (e.g. front-face displacement) [m].

    Returns
    -------
    ndarray
        ``s / max(s)``; raises if the curve never swells (max <= 0).
    """
    s = np.asarray(swelling, float)
    peak = np.nanmax(s) if s.size else np.nan
    if not peak > 0:
        raise ValueError("swelling curve has no positive maximum; cannot normalise")
    return s / peak


def thickness_swelling(front_z, back_z):
    """Change of the tablet thickness between the front- and back-face probes [m].

    The thesis's DEM records the front-face swelling only (section 5.2.3: its
    flow cell, whose THz signal reflects both faces, was not modelled).  The
    simulated tablet floats free, so once the liquid is deep the swelling
    below pushes the back face down as much as the front face up; the front
    face alone then plateaus while the tablet still thickens.  This is the
    two-face quantity, the closer analogue of the flow-cell signal.

    Parameters
    ----------
    front_z, back_z : array_like
        Mean height of the front-face and back-face probe particles over time
        (``front_probe_z_m``, ``back_probe_z_m`` of a run's time series) [m];
        the first point is the reference.

    Returns
    -------
    ndarray
        ``(front_z - back_z) - (front_z[0] - back_z[0])`` [m].
    """
    f = np.asarray(front_z, float)
    b = np.asarray(back_z, float)
    if f.shape != b.shape or f.ndim != 1 or f.size == 0:
        raise ValueError(f"front_z and back_z must be non-empty 1-D arrays of one shape, got {f.shape} and {b.shape}")
    h = f - b
    return h - h[0]


MAX_REL_TOL = 0.01
"""Relative tolerance of the swelling maximum: its time is the first within 1 % of the peak (the stop rule's
default ``stop_rel_tol``; a run's own value is in its manifest's parameters)."""


def swelling_maximum(t, swelling, rel_tol=MAX_REL_TOL) -> tuple[float, float]:
    """The swelling maximum of a run: ``(t_max, swelling_max)``, the one definition the driver, the stop rule,
    the summary, the report, the validation and the DoE use.

    ``t_max`` is :func:`time_of_max` with ``rel_tol`` over the finite points (a slowly creeping plateau
    would otherwise move it to the last, highest point); ``(nan, nan)`` without a finite point.
    """
    t = np.asarray(t, float)
    s = np.asarray(swelling, float)
    ok = np.isfinite(s)
    if not ok.any():
        return float("nan"), float("nan")
    return time_of_max(t[ok], s[ok], rel_tol), float(np.max(s[ok]))


def time_of_max(t, swelling, rel_tol=0.0):
    """Time at which a swelling curve reaches its maximum ("time to maximum swelling capacity").

    Parameters
    ----------
    t : array_like
        Times, increasing [any unit; ``T*`` gives ``T*_max``].
    swelling : array_like
        Swelling at those times.
    rel_tol : float, optional
        Return the first time the curve comes within ``rel_tol * max`` of its
        maximum instead of the arg-max itself; makes the detection robust to
        noise on a plateau (``0`` = plain arg-max, first occurrence).

    Returns
    -------
    float
        The time of the maximum (``nan`` for an empty curve).
    """
    t = np.asarray(t, float)
    s = np.asarray(swelling, float)
    if t.shape != s.shape:
        raise ValueError(f"t and swelling must have the same shape, got {t.shape} and {s.shape}")
    if t.size == 0:
        return float("nan")
    if np.any(np.diff(t) < 0):
        raise ValueError("t must be non-decreasing")
    if not 0.0 <= rel_tol < 1.0:
        raise ValueError(f"rel_tol must lie in [0, 1), got {rel_tol!r}")
    peak = np.nanmax(s)
    threshold = peak - rel_tol * abs(peak)
    return float(t[np.argmax(s >= threshold)])


def deepest_dip(t, values) -> tuple[float, float, float, float]:
    """The deepest fall of a series below its first value, and when it came back.

    For the pore radius ahead of the liquid front: the thesis reads a fall of it behind and ahead of the front
    as closure of the pores by swelling particles (sections 5.3 and 6.4).

    Parameters
    ----------
    t : array_like
        Times, non-decreasing [s].
    values : array_like
        The series at those times; non-finite values are skipped.

    Returns
    -------
    first, minimum, t_min, t_back : float
        The first finite value, the smallest, the time of the smallest (first occurrence) and the first time
        after it at which the series is back at ``first`` or above (``nan`` if it never is, or if the series
        never fell below ``first``: then ``t_min`` is the first time); all ``nan`` for a series without finite
        values.
    """
    t = np.asarray(t, float)
    v = np.asarray(values, float)
    if t.shape != v.shape:
        raise ValueError(f"t and values must have the same shape, got {t.shape} and {v.shape}")
    if np.any(np.diff(t) < 0):
        raise ValueError("t must be non-decreasing")
    ok = np.isfinite(v)
    if not ok.any():
        return (float("nan"),) * 4
    t, v = t[ok], v[ok]
    i = int(np.argmin(v))
    first, low = float(v[0]), float(v[i])
    if low >= first:
        return first, first, float(t[0]), float("nan")
    back = np.flatnonzero(v[i:] >= first)
    return first, low, float(t[i]), float(t[i + back[0]]) if back.size else float("nan")


def rmse(a, b):
    """Root-mean-square difference of two equally sampled curves [unit of the inputs]."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
    return float(np.sqrt(np.mean((a - b) ** 2)))


def rmse_on_grid(t_a, a, t_b, b, n=200):
    """RMSE of two curves sampled at different times, compared on their common time span.

    Both are linearly interpolated onto ``n`` points spanning the overlap of
    ``t_a`` and ``t_b``.
    """
    t_a, a, t_b, b = (np.asarray(x, float) for x in (t_a, a, t_b, b))
    lo, hi = max(t_a[0], t_b[0]), min(t_a[-1], t_b[-1])
    if not hi > lo:
        raise ValueError("the two curves do not overlap in time")
    grid = np.linspace(lo, hi, n)
    return rmse(np.interp(grid, t_a, a), np.interp(grid, t_b, b))


def minmax_scale(x):
    """Scale to [0, 1] by the observed minimum and maximum (section 5.2.3 calibration)."""
    x = np.asarray(x, float)
    lo, hi = np.nanmin(x), np.nanmax(x)
    if not hi > lo:
        raise ValueError("cannot min-max scale a constant series")
    return (x - lo) / (hi - lo)
