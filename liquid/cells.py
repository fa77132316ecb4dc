"""Pore cells of a sphere packing: the tetrahedra of a triangulation of the sphere centres (section 5.2.3).

The thesis's pore units are the cells of YADE's PFV triangulation: tetrahedra
with four particle centres as vertices, whose pore size is the radius of the
largest sphere fitting between the four particles and whose porosity is the
part of the tetrahedron outside them (Chareyre et al. 2012, Sweijen et al.
2017a).  This module computes the same quantities with SciPy's Delaunay
triangulation, vectorised over all cells:

* pore centre ``p``: the *power centre* of the four spheres,
  ``|p - x_i|^2 - r_i^2`` equal for all four (the vertex of the power diagram,
  which the regular triangulation of PFV is dual to);
* inscribed radius: ``min_i(|p - x_i| - r_i)``, clipped at 0 - exact for four
  equal spheres (the sphere tangent to all of them);
* porosity: ``1 - sum_i Omega_i r_i^3 / 3 / V`` with ``Omega_i`` the solid
  angle of the tetrahedron at vertex ``i`` (Van Oosterom & Strackee 1983) -
  like PFV it counts each sphere's sector in full, so overlaps are counted
  twice and compacted packings give low or negative cell porosities.

Why not ``TwoPhaseFlowEngine.initialization()``: in Debian's YADE 2023.02a a
second triangulation in the same process failed with a CGAL precondition
error or a segmentation fault on our compacts (also in a fresh scene), while
the first one worked; a run needs one triangulation per update.

``triangulation = "regular"`` uses CGAL's ``Regular_triangulation_3`` of the centres weighted by
``r^2`` (the triangulation PFV builds; PyPI package ``cgal``) instead of SciPy's Delaunay
triangulation; the cells are measured the same way.
``tests/test_disintegration_yade.py`` compares this module with PFV's first
triangulation of a compact.  For equal radii the Delaunay triangulation of
the centres and PFV's regular triangulation coincide; with the thesis's size
spread (+-18 %) they differ in a few cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay


@dataclass(frozen=True)
class PoreCells:
    """Cells of a packing (arrays of length M), SI units.

    Attributes
    ----------
    vertices : (M, 4) ndarray of int
        Particle indices of each tetrahedron.
    centre : (M, 3) ndarray
        Power centre of the four spheres [m] (clipped into the tetrahedron's bounding box).
    barycentre : (M, 3) ndarray
        Mean of the four particle centres [m].
    inscribed_radius : (M,) ndarray
        Pore radius [m].
    volume : (M,) ndarray
        Tetrahedron volume [m^3].
    porosity : (M,) ndarray
        Void fraction of the tetrahedron [-] (may be negative, see module notes).
    """

    vertices: np.ndarray
    centre: np.ndarray
    barycentre: np.ndarray
    inscribed_radius: np.ndarray
    volume: np.ndarray
    porosity: np.ndarray

    def select(self, mask) -> "PoreCells":
        m = np.asarray(mask, bool)
        return PoreCells(*(getattr(self, f)[m] for f in self.__dataclass_fields__))

    def __len__(self) -> int:
        return int(self.volume.size)


def solid_angles(x):
    """Solid angle [sr] of tetrahedra at each of their vertices.

    Parameters
    ----------
    x : (M, 4, 3) array_like
        Vertex coordinates.

    Returns
    -------
    (M, 4) ndarray
        ``Omega_i`` (they sum to less than 2 pi per tetrahedron; around an
        interior vertex of a triangulation they sum to 4 pi).
    """
    x = np.asarray(x, float)
    out = np.empty(x.shape[:2])
    for i in range(4):
        others = [j for j in range(4) if j != i]
        a, b, c = (x[:, j] - x[:, i] for j in others)
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        num = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
        den = (
            la * lb * lc
            + np.einsum("ij,ij->i", a, b) * lc
            + np.einsum("ij,ij->i", a, c) * lb
            + np.einsum("ij,ij->i", b, c) * la
        )
        out[:, i] = 2.0 * np.arctan2(num, den)
    return out


TRIANGULATIONS = ("delaunay", "regular")


def regular_simplices(centres, radii) -> np.ndarray:
    """Tetrahedra (M, 4) of the regular (weighted Delaunay) triangulation of spheres, weights ``r^2``.

    CGAL's ``Regular_triangulation_3``, the triangulation of YADE's PFV.  A sphere whose power cell
    is empty (hidden inside its neighbours' power cells) is no vertex of any tetrahedron.

    Raises
    ------
    ImportError
        The PyPI package ``cgal`` is not installed.
    """
    try:
        from CGAL.CGAL_Kernel import Point_3, Weighted_point_3
        from CGAL.CGAL_Triangulation_3 import Regular_triangulation_3
    except ImportError as exc:  # pragma: no cover - cgal is pinned in requirements.lock
        raise ImportError("triangulation = 'regular' needs the PyPI package cgal (make venv installs it)") from exc
    x = np.asarray(centres, float)
    r = np.asarray(radii, float)
    rt = Regular_triangulation_3()
    rt.insert([Weighted_point_3(Point_3(*map(float, p)), float(w * w)) for p, w in zip(x, r)])
    index = {tuple(map(float, p)): i for i, p in enumerate(x)}
    out = []
    for cell in rt.finite_cells():
        row = []
        for k in range(4):
            q = cell.vertex(k).point().point()
            row.append(index[(q.x(), q.y(), q.z())])
        out.append(row)
    return np.array(out, dtype=np.int64).reshape(-1, 4)


def pore_cells(centres, radii, min_volume_fraction=1e-6, triangulation="delaunay") -> PoreCells:
    """Triangulate a sphere packing and measure every cell.

    Parameters
    ----------
    centres : (N, 3) array_like
        Sphere centres [m] (N >= 5, not all coplanar).
    radii : (N,) array_like
        Sphere radii [m].
    min_volume_fraction : float
        Cells with a volume below this fraction of the mean sphere volume
        (flat slivers on the hull) are dropped.
    triangulation : str
        ``"delaunay"`` (SciPy, of the centres) or ``"regular"`` (CGAL, weighted by ``r^2``, as PFV).

    Returns
    -------
    PoreCells
    """
    x = np.asarray(centres, float)
    r = np.asarray(radii, float)
    if x.ndim != 2 or x.shape[1] != 3 or r.shape != (x.shape[0],):
        raise ValueError(f"centres must be (N, 3) and radii (N,), got {x.shape} and {r.shape}")
    if triangulation == "delaunay":
        v = Delaunay(x).simplices.astype(np.int64)
    elif triangulation == "regular":
        v = regular_simplices(x, r)
    else:
        raise ValueError(f"triangulation must be one of {TRIANGULATIONS}, got {triangulation!r}")
    X = x[v]
    R = r[v]
    e = X[:, 1:] - X[:, :1]
    vol = np.abs(np.linalg.det(e)) / 6.0
    keep = vol > min_volume_fraction * (4.0 / 3.0 * np.pi * np.mean(r) ** 3)
    v, X, R, e, vol = v[keep], X[keep], R[keep], e[keep], vol[keep]
    # power centre: 2 (x_i - x_0).p = |x_i|^2 - |x_0|^2 - (r_i^2 - r_0^2), i = 1..3
    rhs = (np.sum(X[:, 1:] ** 2, axis=2) - np.sum(X[:, :1] ** 2, axis=2)) - (R[:, 1:] ** 2 - R[:, :1] ** 2)
    p = np.linalg.solve(2.0 * e, rhs[..., None])[..., 0]
    lo, hi = X.min(axis=1), X.max(axis=1)
    p = np.clip(p, lo, hi)
    gap = np.linalg.norm(p[:, None, :] - X, axis=2) - R
    inscribed = np.maximum(gap.min(axis=1), 0.0)
    omega = solid_angles(X)
    solid = np.sum(omega * R**3, axis=1) / 3.0
    return PoreCells(
        vertices=v,
        centre=p,
        barycentre=X.mean(axis=1),
        inscribed_radius=inscribed,
        volume=vol,
        porosity=1.0 - solid / vol,
    )
