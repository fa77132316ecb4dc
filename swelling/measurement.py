"""Measurement stage of the video pipeline: particle size and shape, and the radius-vs-time table.

From the particle mask of one frame (:mod:`swelling.segmentation`) and the
pixel size (:class:`swelling.frames.PixelSize`), :func:`measure_particle`
gives the centroid, the mean centroid-to-edge radius ``r_p`` and its spread
``sigma_r``, the area, the perimeter and the axes of the equivalent ellipse
(thesis Sec. 4.2.4, Appendix A.1); over all frames, :func:`swelling_table`
gives the results table of Appendix A.1 with the relative changes and their
errors.  Third stage of :mod:`swelling.imaging`.

Units: lengths [um], areas [um^2], angles [deg], times [s], relative changes
and their errors [%]; masks and boundaries are in pixel coordinates
``(row, col)`` [px].

Differences from the thesis MATLAB (Appendix A.1), on purpose:

* The edge points of the centroid-to-edge distances are the vertices of the
  sub-pixel boundary (marching squares, :func:`skimage.measure.find_contours`)
  and the mean and standard deviation are weighted by boundary length, i.e.
  they are perimeter averages.  For the threshold path the boundary is the
  mask outline (between particle and background pixels); for the edge path
  it runs through the centres of the detected edge pixels, which lie on the
  intensity edge.  Unweighted edge-pixel centres (as in A.1) bias ``r_p`` by
  about -0.45 px and weight diagonal stretches less.
* The perimeter is the length of the boundary polygon simplified to a
  tolerance of one pixel (within ~0.5 % of the true perimeter of ellipses of
  20-120 px); :func:`skimage.measure.perimeter` over-estimates by 2-5 % and
  its Crofton variant supports only square pixels.
* Area, centroid and the axes of the equivalent ellipse come from the
  image moments (:func:`skimage.measure.inertia_tensor_eigvals`, the
  ``regionprops`` formulas) of a coverage image in which, for the edge path,
  the edge pixels count one half - otherwise the filled edge mask is half a
  pixel too large all round.
* Errors of the relative area and volume changes are first-order
  propagations of ``sigma_r`` and ``sigma_r0``; the A.1 expressions lack some
  squares.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from skimage import measure, segmentation

from .segmentation import NoParticleError

# --------------------------------------------------------------------------- measurement


@dataclass(frozen=True)
class ParticleMeasurement:
    """Size and shape of the particle in one frame (physical units).

    Attributes
    ----------
    centroid_um : tuple of float
        ``(x, y)`` [um] from the image origin (top-left pixel centre).
    r_p_um : float
        Perimeter-mean centroid-to-edge distance [um].
    sigma_r_um : float
        Its perimeter-weighted standard deviation [um].
    area_um2 : float
        Area [um^2].
    perimeter_um : float
        Perimeter [um].
    major_axis_um, minor_axis_um : float
        Axis lengths of the ellipse with the same second moments [um].
    orientation_deg : float
        Angle of the major axis to the row axis (scikit-image convention) [deg].
    boundary_px : (K, 2) ndarray
        Closed boundary ``(row, col)`` [px], for overlays.
    """

    centroid_um: tuple
    r_p_um: float
    sigma_r_um: float
    area_um2: float
    perimeter_um: float
    major_axis_um: float
    minor_axis_um: float
    orientation_deg: float
    boundary_px: np.ndarray = field(repr=False)

    @property
    def circularity(self):
        """``2 sqrt(pi A) / P`` [-]: perimeter of the equal-area circle over the perimeter (S50 of Sec. 4.2.2)."""
        return 2.0 * np.sqrt(np.pi * self.area_um2) / self.perimeter_um


def particle_boundary(mask, through_edge_pixels=False):
    """Closed sub-pixel boundary of a particle mask.

    Parameters
    ----------
    mask : (rows, cols) ndarray of bool
        One particle (holes filled).
    through_edge_pixels : bool
        False: the outline between particle and background pixels.  True:
        the polygon through the centres of the particle's boundary pixels
        (for masks made by filling detected edges, whose pixels lie on the
        intensity edge).

    Returns
    -------
    (K, 2) ndarray
        ``(row, col)`` [px]; first vertex repeated at the end.
    """
    values = np.pad(mask.astype(float), 1)
    level = 0.5
    if through_edge_pixels:
        inner = np.pad(segmentation.find_boundaries(mask, mode="inner"), 1)
        values = values - 0.5 * inner
        level = 0.5 - 1e-6
    contours = measure.find_contours(values, level)
    if not contours:
        raise NoParticleError("particle has no boundary")
    return max(contours, key=len) - 1.0


def coverage_image(mask, through_edge_pixels=False):
    """Fraction of each pixel inside the particle boundary of :func:`particle_boundary` [-].

    1 inside the mask and 0 outside; with ``through_edge_pixels`` the
    boundary pixels count one half, since the boundary runs through their
    centres.  Areas and moments of this image are those of the region inside
    the boundary to within quantisation, for either boundary definition.
    """
    weights = mask.astype(float)
    if through_edge_pixels:
        weights -= 0.5 * segmentation.find_boundaries(mask, mode="inner")
    return weights


def measure_particle(mask, pixel_size, through_edge_pixels=False):
    """Centroid, radius and shape of a particle (thesis Sec. 4.2.4, A.1).

    ``r_p`` is the mean of the distances from the centroid to the boundary
    and ``sigma_r`` their standard deviation, both weighted by boundary
    length (perimeter averages).  Area, centroid and the axis lengths of the
    ellipse with the same second moments (``4 sqrt(eigenvalue)``, as
    :func:`skimage.measure.regionprops`) come from the moments of
    :func:`coverage_image` (equal to the ``regionprops`` values for a binary
    mask).  Coordinates are scaled by the pixel size before anything is
    computed, so anisotropic pixels are exact.

    Parameters
    ----------
    mask : (rows, cols) ndarray of bool
        Particle pixels.
    pixel_size : PixelSize
    through_edge_pixels : bool
        See :func:`particle_boundary` (True for the edge path).

    Returns
    -------
    ParticleMeasurement
    """
    spacing = pixel_size.spacing
    weights = coverage_image(mask, through_edge_pixels)
    cy, cx = measure.centroid(weights, spacing=spacing)
    inertia = measure.inertia_tensor(weights, spacing=spacing)
    l_major, l_minor = measure.inertia_tensor_eigvals(weights, T=inertia, spacing=spacing)
    a, b, _, c = inertia.ravel()
    orientation = 0.5 * np.arctan2(-2.0 * b, c - a)  # regionprops convention
    boundary = particle_boundary(mask, through_edge_pixels)
    pts = boundary * np.asarray(spacing)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    weight = 0.5 * (seg + np.roll(seg, 1))  # half of each adjacent segment per vertex (closed)
    dist = np.hypot(pts[:-1, 0] - cy, pts[:-1, 1] - cx)
    r_p = float(np.sum(weight * dist) / np.sum(weight))
    sigma_r = float(np.sqrt(np.sum(weight * (dist - r_p) ** 2) / np.sum(weight)))
    simple = measure.approximate_polygon(boundary, tolerance=1.0) * np.asarray(spacing)
    perimeter = float(np.sum(np.hypot(*np.diff(simple, axis=0).T)))
    return ParticleMeasurement(
        centroid_um=(float(cx), float(cy)),
        r_p_um=r_p,
        sigma_r_um=sigma_r,
        area_um2=float(weights.sum() * pixel_size.area_um2),
        perimeter_um=perimeter,
        major_axis_um=float(4.0 * np.sqrt(max(l_major, 0.0))),
        minor_axis_um=float(4.0 * np.sqrt(max(l_minor, 0.0))),
        orientation_deg=float(np.rad2deg(orientation)),
        boundary_px=boundary,
    )


# --------------------------------------------------------------------------- results table

COLUMNS = (
    "frame",
    "t_s",
    "area_um2",
    "perimeter_um",
    "major_axis_um",
    "minor_axis_um",
    "r_p_um",
    "sigma_r_um",
    "delta_r_um",
    "sigma_delta_r_um",
    "r_rel_pct",
    "sigma_r_rel_pct",
    "area_rel_pct",
    "sigma_area_rel_pct",
    "volume_rel_pct",
    "sigma_volume_rel_pct",
    "circularity",
    "centroid_x_um",
    "centroid_y_um",
    "orientation_deg",
)
"""Columns of :func:`swelling_table` (units after the last underscore; ``pct`` = %)."""


def swelling_table(frames, times, measurements):
    """Results table of Appendix A.1 (one row per frame, tidy).

    With ``r = r_p``, ``s = sigma_r`` and index 0 for the first frame:

    * ``delta_r = r - r0``, ``sigma_delta_r = sqrt(s^2 + s0^2)``
    * ``r_rel = 100 (r / r0 - 1)``, error ``100 / r0 sqrt(s^2 + (r / r0)^2 s0^2)``
    * ``area_rel = 100 ((r / r0)^2 - 1)`` (sphere surface ``4 pi r^2``),
      error ``100 sqrt((2 r s / r0^2)^2 + (2 r^2 s0 / r0^3)^2)``
    * ``volume_rel = 100 ((r / r0)^3 - 1)`` (``4/3 pi r^3``), error
      ``100 sqrt((3 r^2 s / r0^3)^2 + (3 r^3 s0 / r0^4)^2)``

    (first-order propagation of independent ``s`` and ``s0``).

    Parameters
    ----------
    frames : sequence of int
        Frame numbers.
    times : sequence of float
        Times [s].
    measurements : sequence of ParticleMeasurement

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`.
    """
    m = measurements
    r = np.array([x.r_p_um for x in m])
    s = np.array([x.sigma_r_um for x in m])
    r0, s0 = r[0], s[0]
    q = r / r0
    table = {
        "frame": np.asarray(frames, dtype=np.int64),
        "t_s": np.asarray(times, float),
        "area_um2": [x.area_um2 for x in m],
        "perimeter_um": [x.perimeter_um for x in m],
        "major_axis_um": [x.major_axis_um for x in m],
        "minor_axis_um": [x.minor_axis_um for x in m],
        "r_p_um": r,
        "sigma_r_um": s,
        "delta_r_um": r - r0,
        "sigma_delta_r_um": np.sqrt(s**2 + s0**2),
        "r_rel_pct": 100.0 * (q - 1.0),
        "sigma_r_rel_pct": 100.0 / r0 * np.sqrt(s**2 + q**2 * s0**2),
        "area_rel_pct": 100.0 * (q**2 - 1.0),
        "sigma_area_rel_pct": 100.0 * np.hypot(2 * r * s / r0**2, 2 * r**2 * s0 / r0**3),
        "volume_rel_pct": 100.0 * (q**3 - 1.0),
        "sigma_volume_rel_pct": 100.0 * np.hypot(3 * r**2 * s / r0**3, 3 * r**3 * s0 / r0**4),
        "circularity": [x.circularity for x in m],
        "centroid_x_um": [x.centroid_um[0] for x in m],
        "centroid_y_um": [x.centroid_um[1] for x in m],
        "orientation_deg": [x.orientation_deg for x in m],
    }
    return pd.DataFrame(table, columns=list(COLUMNS))
