"""Voxel images of the sphere packing, cumulative porosity maps and porosity profiles (section 5.2.3, Fig. 5.10-5.11).

The thesis made a 3D voxel image of the tablet from the particles' positions
and radii with PoreSpy, cut a central cuboid of 1400 x 1400 x 800 um out of it
(its simulated tablet: 2 mm diameter, 1 mm thickness, ``params`` ``tablet.simulated``)
and summed the void voxels along x, y and z divided by the number of voxels
along that axis: a *cumulative porosity map* is the void fraction of every
column of voxels, a 2-D image per axis.

Here:

* :func:`void_image` inserts the spheres with PoreSpy's own insertion routine
  (``porespy.tools._insert_disks_at_points``, the numba kernel that
  ``porespy.generators.spheres_from_coords`` wraps).  We call the kernel rather
  than ``spheres_from_coords`` because the latter shifts the coordinates to
  start at zero and crops the image to the spheres' bounding box, which loses
  the image's position in the tablet.  Like PoreSpy, centres are snapped to the
  nearest voxel centre and radii rounded to whole voxels; a voxel is solid when
  its centre lies inside (or on) a sphere.  The rounding is the discretisation
  error that :func:`convergence` measures.
* :func:`central_cuboid` scales the thesis's cuboid with the tablet: the same
  fractions of the diameter (1.4/2 = 0.7) and thickness (0.8/1 = 0.8).
* :func:`cumulative_porosity_maps`, :func:`porosity_profile` (PoreSpy's
  ``porosity_profile``) and :func:`porosity` (PoreSpy's ``porosity``).

``DEFAULT_VOXEL_SIZE`` is 2 um, chosen from the convergence check recorded in
``docs/validation/voxel_convergence.csv`` (``make bench-analysis``; rule: the
coarsest size that, with every finer one, stays within 0.25 percentage points
of the 1 um porosity).  On the thesis-scale PH101 15 % compact and on the
synthetic benchmark packing the cuboid porosity at 2 um is 0.13 and 0.23
points above the 1 um value; at 3-5 um it is 0.45-1.4 points above.  The bias
is one-sided: snapping centres to voxel centres scatters the centre distances,
and since an overlap lens grows convexly as two spheres approach, the scatter
enlarges the overlaps on average and leaves more void.  A thesis-scale cuboid at
2 um is 0.19 billion voxels (190 MB as booleans).

PoreSpy is imported inside the functions that need it (never at module import):
``analysis.summary`` and the report builder import this module without paying
PoreSpy's ~10 s import, and nothing here may run inside a YADE process.
Lengths [m].
"""

from __future__ import annotations

import math
import time
from functools import lru_cache

import numpy as np
import pandas as pd

#: Cuboid of the thesis's cumulative porosity maps, x, y, z [m] (section 5.2.3).
THESIS_CUBOID_M = (1.4e-3, 1.4e-3, 0.8e-3)
#: Default voxel edge [m]; see the module docstring and docs/validation/voxel_convergence.csv.
DEFAULT_VOXEL_SIZE = 2e-6
AXES = ("x", "y", "z")


def box_outside_fraction(lo, hi, axis_xy, radius, n=801) -> float:
    """Share of a box's x-y cross-section that lies outside a cylindrical tablet [-].

    The thesis measures porosity with ``voxelPorosity`` in the tablet's bounding box shrunk by a few
    D50; a square box around a cylinder reaches outside it in its corners, and that empty space counts
    as pore (5.6 % of the box at the thesis's 1 mm radius and 2 D50 shrink, 11 % for the demo's
    0.4 mm and 0.5 D50).  Estimated on an ``n`` x ``n`` grid of cell centres.

    Parameters
    ----------
    lo, hi : array_like
        Box corners [m] (only x and y are used).
    axis_xy : array_like
        x, y of the tablet's axis [m].
    radius : float
        Tablet radius [m].
    n : int
        Grid points per side.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    h = (hi[:2] - lo[:2]) / n
    x = lo[0] + (np.arange(n) + 0.5) * h[0] - float(axis_xy[0])
    y = lo[1] + (np.arange(n) + 0.5) * h[1] - float(axis_xy[1])
    return float(np.mean(x[:, None] ** 2 + y[None, :] ** 2 > float(radius) ** 2))


def porosity_inside_cylinder(eps_box: float, outside: float) -> float:
    """Porosity of the tablet alone from a box porosity whose share ``outside`` lies outside it (all void) [-]."""
    if not 0.0 <= outside < 1.0:
        return math.nan
    return (float(eps_box) - outside) / (1.0 - outside)


@lru_cache(maxsize=1)
def cuboid_fractions() -> tuple[float, float, float]:
    """Thesis cuboid as fractions of the simulated tablet's diameter (x, y) and thickness (z) [-].

    ``1.4 mm / 2 mm`` and ``0.8 mm / 1 mm`` with the tablet of ``params`` ``tablet.simulated``.
    """
    import params

    sim = params.load_tablets()["simulated"].values
    d, h = sim["diameter"], sim["thickness"]
    return (THESIS_CUBOID_M[0] / d, THESIS_CUBOID_M[1] / d, THESIS_CUBOID_M[2] / h)


def tablet_centre(positions, radii, z_top=None) -> np.ndarray:
    """Centre of a tablet [m]: median x and y of the particle centres; in z the middle between the
    lowest sphere bottom and ``z_top`` (the snapshot's reference surface), or the highest sphere top.
    """
    p = np.asarray(positions, float).reshape(-1, 3)
    r = np.asarray(radii, float)
    top = (p[:, 2] + r).max() if z_top is None else float(z_top)
    return np.array([np.median(p[:, 0]), np.median(p[:, 1]), 0.5 * ((p[:, 2] - r).min() + top)])


def central_cuboid(tablet_radius, tablet_height, centre, fractions=None):
    """Corners of the analysis cuboid at the centre of a tablet (Fig. 5.10-5.11).

    Parameters
    ----------
    tablet_radius : float
        Tablet radius ``R`` [m].
    tablet_height : float
        Tablet thickness ``H`` [m].
    centre : (3,) array_like
        Tablet centre [m] (e.g. :func:`tablet_centre`).
    fractions : (3,) array_like, optional
        Edge lengths as fractions of ``2R, 2R, H``; default :func:`cuboid_fractions`
        (1400 x 1400 x 800 um for the thesis's 2 mm x 1 mm tablet).

    Returns
    -------
    lo, hi : ndarray
        Lower and upper corners [m].
    """
    f = np.asarray(cuboid_fractions() if fractions is None else fractions, float)
    size = f * np.array([2.0 * tablet_radius, 2.0 * tablet_radius, tablet_height])
    c = np.asarray(centre, float)
    return c - size / 2.0, c + size / 2.0


def grid_shape(lo, hi, voxel_size) -> tuple[int, int, int]:
    """Number of voxels along x, y, z of the box ``[lo, hi]`` (edges rounded to whole voxels)."""
    n = np.rint((np.asarray(hi, float) - np.asarray(lo, float)) / voxel_size).astype(np.int64)
    if np.any(n < 1):
        raise ValueError(f"box {lo}..{hi} is smaller than one voxel of {voxel_size} m")
    return tuple(int(v) for v in n)


def void_image(centres, radii, lo, hi, voxel_size) -> np.ndarray:
    """Boolean voxel image of a box, ``True`` where the voxel centre lies outside every sphere (PoreSpy convention).

    Parameters
    ----------
    centres : (N, 3) array_like
        Sphere centres [m].
    radii : (N,) array_like
        Sphere radii [m].
    lo, hi : (3,) array_like
        Box corners [m]; voxel ``(i, j, k)`` is centred at ``lo + (i + 1/2, j + 1/2, k + 1/2) voxel_size``.
    voxel_size : float
        Voxel edge [m].

    Returns
    -------
    ndarray of bool, shape :func:`grid_shape`
        Void image (``True`` = pore).  Spheres cut by the box faces are included.
    """
    from porespy.tools import _insert_disks_at_points

    if not voxel_size > 0:
        raise ValueError(f"voxel_size must be > 0, got {voxel_size!r}")
    lo = np.asarray(lo, float)
    shape = grid_shape(lo, hi, voxel_size)
    c = np.rint((np.asarray(centres, float).reshape(-1, 3) - lo) / voxel_size - 0.5).astype(np.int64)
    r = np.rint(np.asarray(radii, float) / voxel_size).astype(np.int64)
    n = np.asarray(shape)
    keep = np.all((c + r[:, None] >= 0) & (c - r[:, None] <= n - 1), axis=1) & (r > 0)
    im = np.zeros(shape, dtype=bool)
    if np.any(keep):
        _insert_disks_at_points(im, np.ascontiguousarray(c[keep].T), np.ascontiguousarray(r[keep]), True, smooth=False)
    np.logical_not(im, out=im)
    return im


def porosity(void) -> float:
    """Void fraction of a void image [-] (``porespy.metrics.porosity``, Eq. 5.13 on voxels)."""
    import porespy

    return float(porespy.metrics.porosity(void))


def cumulative_porosity_maps(void) -> dict:
    """Cumulative porosity maps (Fig. 5.10-5.11): void fraction of every column of voxels along each axis.

    Parameters
    ----------
    void : (nx, ny, nz) ndarray of bool
        Void image (``True`` = pore).

    Returns
    -------
    dict
        ``{"x": (ny, nz), "y": (nx, nz), "z": (nx, ny)}`` arrays of void fraction [-]; the map
        along ``z`` is the top view.
    """
    v = np.asarray(void)
    if v.ndim != 3:
        raise ValueError(f"expected a 3-D image, got shape {v.shape}")
    return {ax: v.mean(axis=i, dtype=np.float64) for i, ax in enumerate(AXES)}


def porosity_profile(void, lo_z, voxel_size, axis=2) -> pd.DataFrame:
    """Porosity of every voxel slice along ``axis`` (``porespy.metrics.porosity_profile``).

    Parameters
    ----------
    void : ndarray of bool
        Void image.
    lo_z : float
        Coordinate of the image's lower face along ``axis`` [m].
    voxel_size : float
        Voxel edge [m].
    axis : int
        0, 1 or 2 (default z).

    Returns
    -------
    DataFrame
        ``<axis>_m`` (slice centre [m]) and ``porosity`` [-].
    """
    import porespy

    res = porespy.metrics.porosity_profile(np.asarray(void), axis=axis, span=1, mode="tile", voxel_size=voxel_size)
    return pd.DataFrame(
        {f"{AXES[axis]}_m": lo_z + np.asarray(res.position, float), "porosity": np.asarray(res.porosity, float)}
    )


def convergence(centres, radii, lo, hi, voxel_sizes) -> pd.DataFrame:
    """Porosity of one box at several voxel sizes, the check behind ``DEFAULT_VOXEL_SIZE``.

    Returns
    -------
    DataFrame
        ``voxel_size_m, voxels, porosity, diff_to_finest_pp`` (percentage points against the
        smallest voxel size), ``seconds`` (voxelisation wall time), sorted by voxel size.
    """
    rows = []
    for h in sorted(float(v) for v in voxel_sizes):
        t0 = time.perf_counter()
        im = void_image(centres, radii, lo, hi, h)
        eps = np.count_nonzero(im) / im.size  # = porosity(im), without PoreSpy's copy of a GB-sized image
        rows.append({"voxel_size_m": h, "voxels": int(im.size), "porosity": eps, "seconds": time.perf_counter() - t0})
        del im
    df = pd.DataFrame(rows)
    df["diff_to_finest_pp"] = 100.0 * (df["porosity"] - df["porosity"].iloc[0])
    return df[["voxel_size_m", "voxels", "porosity", "diff_to_finest_pp", "seconds"]]


def coarsest_converged(table: pd.DataFrame, tolerance_pp=0.25) -> float:
    """Largest voxel size whose porosity, and that of every finer one, is within ``tolerance_pp`` points
    of the finest."""
    t = table.sort_values("voxel_size_m").reset_index(drop=True)
    ok = (t["diff_to_finest_pp"].abs() <= tolerance_pp).to_numpy()
    n_ok = int(np.argmin(ok)) if not ok.all() else len(ok)
    return float(t["voxel_size_m"].iloc[max(n_ok - 1, 0)])


def voxel_box_corner_fraction(radius=1e-3, shrink=2 * 79e-6, n=2001) -> float:
    """Share of the thesis's voxel box (the tablet's bounding square shrunk by ``shrink`` [m])
    outside a cylinder of ``radius`` [m]."""
    half = radius - shrink
    return box_outside_fraction((-half, -half), (half, half), (0.0, 0.0), radius, n)
