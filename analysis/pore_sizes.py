"""Pore sizes from the triangulation cells: distributions, the front split, pores followed in time
(Fig. 5.9, 5.12, 5.13, 6.10b).

A *pore* is a cell of the regular triangulation of the particle centres (YADE's
PFV engine, section 5.2.3): its size is the inscribed radius, its position the
cell centre.  The snapshots hold the cells inside the tablet (fictitious cells
dropped, ``docs/run_format.md``).  The thesis's filters (section 6.2.2,
Appendix A.2.2 script, :class:`liquid.pores.PoreSampling`): inscribed radius
below ``max_pore_radius`` (100 um) for every pore statistic, and, where a cell
porosity is used, porosity in ``[cell_porosity_min, cell_porosity_max]`` = [0, 0.5].

Matching pores between two times (PS/PS0, Fig. 5.12b, 5.13)
-----------------------------------------------------------
The thesis does not say how a pore at time t was paired with its initial size
PS0.  The snapshots carry no cell-vertex ids, so we match by position:

1. the initial cell centres are carried with the packing to time t: each moves
   by the inverse-distance-weighted mean displacement of its ``k`` = 4 nearest
   particles at t = 0 (the four particles of a tetrahedral cell are its four
   nearest centres up to degenerate cases), so the swelling tablet's rise
   (tens of um at the top, as large as the cell spacing) does not scramble
   the pairing;
2. an advected initial centre and a cell at t are a pair when each is the
   other's nearest neighbour (``scipy.spatial.cKDTree``) and they are closer
   than ``max_distance`` (default: half the median nearest-neighbour distance
   of the initial centres).  Pores that collapsed, opened or were re-triangulated
   find no partner and are left out.

``PS/PS0`` of a group of pores is the ratio of their mean sizes,
``mean(r_t) / mean(r_0)`` over the matched pairs (less noisy than the mean of
per-pore ratios, which small ``r_0`` dominate).  "Behind the front" is the
wetted side, ``z >= z_front = z_top - L``; "ahead" is ``z < z_front``.
Lengths [m].
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from liquid.pores import PoreSampling

#: Fig. 5.12b: pores "up to 0.2 mm behind the liquid front" [m].
BEHIND_WINDOW = 2e-4
#: Fig. 5.13: "pores < 30 um" (initial size) [m].
SMALL_PORE = 30e-6
#: Default PSD bins: 0-100 um in 2.5 um steps [m].
DEFAULT_BINS = np.linspace(0.0, 100e-6, 41)


def pore_mask(radius, porosity=None, rules: PoreSampling = PoreSampling()):
    """Cells the thesis keeps: finite inscribed radius in ``[0, max_pore_radius)``; porosity in range if given.

    Parameters
    ----------
    radius : (M,) array_like
        Inscribed radii [m].
    porosity : (M,) array_like, optional
        Cell porosities [-]; when given, cells outside ``[cell_porosity_min, cell_porosity_max]`` are dropped too.
    rules : PoreSampling

    Returns
    -------
    ndarray of bool
    """
    r = np.asarray(radius, float)
    keep = np.isfinite(r) & (r >= 0.0) & (r < rules.max_pore_radius)
    if porosity is not None:
        p = np.asarray(porosity, float)
        keep &= (p >= rules.cell_porosity_min) & (p <= rules.cell_porosity_max)
    return keep


def void_volume(cell_volume, cell_porosity):
    """Pore volume of each cell, ``V_cell * eps_cell`` with ``eps_cell`` clipped to [0, 1] [m^3].

    Cell porosities double-count sphere overlaps and can be negative in dense
    packings; such cells carry no pore volume.
    """
    return np.asarray(cell_volume, float) * np.clip(np.asarray(cell_porosity, float), 0.0, 1.0)


def pore_size_distribution(radius, weights=None, bins=None, mask=None) -> pd.DataFrame:
    """Pore-size distribution of a set of cells (Fig. 5.9), by number or weighted.

    Parameters
    ----------
    radius : (M,) array_like
        Inscribed radii [m].
    weights : (M,) array_like, optional
        Weight of each cell (e.g. :func:`void_volume` for a volume-weighted PSD); default 1 (by number).
    bins : array_like, optional
        Bin edges [m]; default :data:`DEFAULT_BINS` (0-100 um, 2.5 um wide).
    mask : (M,) array_like of bool, optional
        Cells to use; default :func:`pore_mask` of ``radius``.

    Returns
    -------
    DataFrame
        ``r_lo_m, r_hi_m, r_mid_m``, ``count`` (cells per bin), ``fraction`` (share of the total
        weight of the kept cells, sums to 1), ``density_per_m`` (``fraction`` / bin width),
        ``cumulative`` [-].
    """
    r = np.asarray(radius, float)
    edges = np.asarray(DEFAULT_BINS if bins is None else bins, float)
    keep = pore_mask(r) if mask is None else np.asarray(mask, bool)
    w = np.ones_like(r) if weights is None else np.asarray(weights, float)
    counts, _ = np.histogram(r[keep], bins=edges)
    wsum, _ = np.histogram(r[keep], bins=edges, weights=w[keep])
    total = wsum.sum()
    frac = wsum / total if total > 0 else np.full(wsum.shape, np.nan)
    return pd.DataFrame(
        {
            "r_lo_m": edges[:-1],
            "r_hi_m": edges[1:],
            "r_mid_m": 0.5 * (edges[:-1] + edges[1:]),
            "count": counts,
            "fraction": frac,
            "density_per_m": frac / np.diff(edges),
            "cumulative": np.cumsum(frac),
        }
    )


def behind_front(z, z_front, window=None):
    """Mask of the cells behind (above, wetted side of) the front, ``z_front <= z [<= z_front + window]``."""
    z = np.asarray(z, float)
    m = z >= z_front
    if window is not None:
        m &= z <= z_front + window
    return m


def ahead_of_front(z, z_front, window=None):
    """Mask of the cells ahead of (below, dry side of) the front, ``[z_front - window <=] z < z_front``."""
    z = np.asarray(z, float)
    m = z < z_front
    if window is not None:
        m &= z >= z_front - window
    return m


def mean_pore_radius(radius, mask=None) -> float:
    """Mean inscribed radius of the cells in ``mask`` that pass :func:`pore_mask` [m] (``nan`` if none; Fig. 5.12a)."""
    r = np.asarray(radius, float)
    keep = pore_mask(r) if mask is None else pore_mask(r) & np.asarray(mask, bool)
    return float(r[keep].mean()) if np.any(keep) else float("nan")


def advect(points, particles0, particles1, k=4):
    """Carry points with the packing: displacement of their ``k`` nearest particles, inverse-distance weighted.

    Parameters
    ----------
    points : (M, 3) array_like
        Positions at the first time [m].
    particles0, particles1 : (N, 3) array_like
        The same particles (same order) at the first and second time [m].
    k : int
        Particles averaged (4: a tetrahedral cell's vertices).

    Returns
    -------
    ndarray (M, 3)
        Predicted positions at the second time [m].
    """
    pts = np.asarray(points, float).reshape(-1, 3)
    p0 = np.asarray(particles0, float).reshape(-1, 3)
    p1 = np.asarray(particles1, float).reshape(-1, 3)
    if p0.shape != p1.shape:
        raise ValueError(f"particle arrays differ in shape: {p0.shape} vs {p1.shape}")
    if len(pts) == 0:
        return pts.copy()
    k = min(int(k), len(p0))
    d, j = cKDTree(p0).query(pts, k=k)
    d, j = d.reshape(len(pts), k), j.reshape(len(pts), k)
    w = 1.0 / np.maximum(d, 1e-12 * max(np.ptp(p0), 1e-30))
    w /= w.sum(axis=1, keepdims=True)
    return pts + np.einsum("mk,mkd->md", w, (p1 - p0)[j])


def default_match_distance(centre0) -> float:
    """Half the median nearest-neighbour distance of a set of cell centres [m]."""
    c = np.asarray(centre0, float).reshape(-1, 3)
    if len(c) < 2:
        return float("inf")
    d, _ = cKDTree(c).query(c, k=2)
    return 0.5 * float(np.median(d[:, 1]))


def match_pores(centre0, centre1, max_distance=None, particles0=None, particles1=None, k=4):
    """Pair the cells of two times by position (mutual nearest neighbours, see the module docstring).

    Parameters
    ----------
    centre0, centre1 : (M0, 3), (M1, 3) array_like
        Cell centres at the initial and later time [m].
    max_distance : float, optional
        Largest distance between an (advected) initial centre and its partner [m];
        default :func:`default_match_distance` of ``centre0``.
    particles0, particles1 : (N, 3) array_like, optional
        Particle centres at both times (same order); when given, ``centre0`` is first
        carried with the packing (:func:`advect`).
    k : int
        Particles per advected centre.

    Returns
    -------
    i0, i1 : ndarray of int
        Indices into ``centre0`` and ``centre1`` of the matched pairs.
    """
    c0 = np.asarray(centre0, float).reshape(-1, 3)
    c1 = np.asarray(centre1, float).reshape(-1, 3)
    empty = np.zeros(0, dtype=np.int64)
    if len(c0) == 0 or len(c1) == 0:
        return empty, empty
    tol = default_match_distance(c0) if max_distance is None else float(max_distance)
    pred = c0 if particles0 is None else advect(c0, particles0, particles1, k)
    d01, j = cKDTree(c1).query(pred, distance_upper_bound=tol)
    _, i = cKDTree(pred).query(c1, distance_upper_bound=tol)
    a = np.flatnonzero(np.isfinite(d01))
    mutual = i[j[a]] == a
    return a[mutual].astype(np.int64), j[a][mutual].astype(np.int64)


def pore_size_ratio(r0, r1) -> float:
    """``PS/PS0 = mean(r1) / mean(r0)`` of matched pores [-] (``nan`` if none)."""
    r0 = np.asarray(r0, float)
    r1 = np.asarray(r1, float)
    if r0.size == 0 or not r0.mean() > 0:
        return float("nan")
    return float(r1.mean() / r0.mean())


def matched_pores(
    cells0: dict, cells1: dict, rules: PoreSampling = PoreSampling(), max_distance=None, k=4
) -> pd.DataFrame:
    """Matched pores of two snapshots as a table, both sizes passing the thesis's radius filter.

    Parameters
    ----------
    cells0, cells1 : dict
        Snapshot dicts (``cell_centre_m``, ``cell_radius_m``, optionally ``position_m`` of the particles;
        ``docs/run_format.md``), initial and later.
    rules : PoreSampling
    max_distance : float, optional
        See :func:`match_pores`.
    k : int
        See :func:`advect`.

    Returns
    -------
    DataFrame
        ``i0, i1, x0_m, y0_m, z0_m, x_m, y_m, z_m, r0_m, r_m, ratio`` (``r_m / r0_m``).
    """
    c0 = np.asarray(cells0["cell_centre_m"], float).reshape(-1, 3)
    c1 = np.asarray(cells1["cell_centre_m"], float).reshape(-1, 3)
    r0 = np.asarray(cells0["cell_radius_m"], float)
    r1 = np.asarray(cells1["cell_radius_m"], float)
    p0, p1 = cells0.get("position_m"), cells1.get("position_m")
    if p0 is None or p1 is None or np.shape(p0) != np.shape(p1):
        p0 = p1 = None  # particles missing or added/removed: match on the raw positions
    i0, i1 = match_pores(c0, c1, max_distance, p0, p1, k)
    ok = pore_mask(r0[i0], rules=rules) & pore_mask(r1[i1], rules=rules)
    i0, i1 = i0[ok], i1[ok]
    return pd.DataFrame(
        {
            "i0": i0,
            "i1": i1,
            "x0_m": c0[i0, 0],
            "y0_m": c0[i0, 1],
            "z0_m": c0[i0, 2],
            "x_m": c1[i1, 0],
            "y_m": c1[i1, 1],
            "z_m": c1[i1, 2],
            "r0_m": r0[i0],
            "r_m": r1[i1],
            "ratio": r1[i1] / np.where(r0[i0] > 0, r0[i0], np.nan),
        }
    )


def ratio_behind_front(pairs: pd.DataFrame, z_front, window=BEHIND_WINDOW) -> tuple[float, int]:
    """``PS/PS0`` of the matched pores up to ``window`` behind the front (Fig. 5.12b), and their number.

    Parameters
    ----------
    pairs : DataFrame
        :func:`matched_pores` output (positions at the later time in ``z_m``).
    z_front : float
        Front height ``z_top - L`` at the later time [m].
    window : float
        Depth of the band behind the front [m] (0.2 mm in the thesis).
    """
    m = behind_front(pairs["z_m"].to_numpy(float), z_front, window)
    return pore_size_ratio(pairs["r0_m"].to_numpy(float)[m], pairs["r_m"].to_numpy(float)[m]), int(m.sum())


def small_pores(pairs: pd.DataFrame, max_initial_radius=SMALL_PORE) -> pd.DataFrame:
    """The matched pores whose initial size is below ``max_initial_radius`` (Fig. 5.13: < 30 um)."""
    return pairs[pairs["r0_m"].to_numpy(float) < max_initial_radius].reset_index(drop=True)


def ratio_by_height(pairs: pd.DataFrame, bin_width, z_range=None) -> pd.DataFrame:
    """``PS/PS0`` of the matched pores in horizontal slabs of ``bin_width`` (the line through Fig. 5.13's points).

    Returns
    -------
    DataFrame
        ``z_lo_m, z_hi_m, z_mid_m, n, ps_ratio`` (ratio of mean sizes in the slab), ``ratio_median``
        (median of the per-pore ratios); slabs without pores are dropped.
    """
    z = pairs["z_m"].to_numpy(float)
    if z.size == 0:
        return pd.DataFrame(columns=["z_lo_m", "z_hi_m", "z_mid_m", "n", "ps_ratio", "ratio_median"])
    lo, hi = (z.min(), z.max()) if z_range is None else z_range
    edges = lo + bin_width * np.arange(int(np.ceil((hi - lo) / bin_width)) + 1)
    if edges[-1] < hi:
        edges = np.append(edges, edges[-1] + bin_width)
    k = np.clip(np.searchsorted(edges, z, side="right") - 1, 0, len(edges) - 2)
    g = pd.DataFrame(
        {
            "k": k,
            "r0": pairs["r0_m"].to_numpy(float),
            "r": pairs["r_m"].to_numpy(float),
            "ratio": pairs["ratio"].to_numpy(float),
        }
    )
    agg = (
        g.groupby("k")
        .agg(n=("r", "size"), r0=("r0", "mean"), r=("r", "mean"), ratio_median=("ratio", "median"))
        .reset_index()
    )
    kk = agg["k"].to_numpy()
    r0m, rm = agg["r0"].to_numpy(), agg["r"].to_numpy()
    ps_ratio = np.divide(
        rm, r0m, out=np.full(rm.shape, np.nan), where=r0m > 0
    )  # undefined where the initial pores had no size
    return pd.DataFrame(
        {
            "z_lo_m": edges[kk],
            "z_hi_m": edges[kk + 1],
            "z_mid_m": 0.5 * (edges[kk] + edges[kk + 1]),
            "n": agg["n"].to_numpy(),
            "ps_ratio": ps_ratio,
            "ratio_median": agg["ratio_median"].to_numpy(),
        }
    )
