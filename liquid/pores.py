"""Pore state that drives the chapter-6 front: ``r_c(t)`` ahead of the front, ``eps(t)`` behind it.

Pure functions on the pore cells of a triangulation (YADE's PFV
``TwoPhaseFlowEngine``: cell centres, inscribed radii, porosities), following
section 6.2.2 and the Appendix A.2.2 script:

* ``r_c``: mean inscribed radius of the cells within ``pore_window`` (0.1 mm)
  ahead of the front, cells larger than ``max_pore_radius`` (100 um) left out;
  frozen once the front is within ``freeze_distance`` (0.2 mm) of the bottom.
* ``eps``: mean porosity of the wetted cells (behind the front), keeping
  cells with porosity in ``[cell_porosity_min, cell_porosity_max]`` = [0, 0.5]
  and inscribed radius below ``max_pore_radius``; the initial porosity
  ``eps0`` is used while ``L <= initial_porosity_depth`` (0.25 mm), where the
  wetted volume is too small to sample.

Per-cell porosity double-counts sphere overlaps, so it is biased low in dense
packings (hence the thesis's filter); :func:`wetted_porosity` is therefore only
one of the options the driver offers (the other is a voxel porosity of the
wetted volume).  Lengths [m]; the front depth ``L`` is measured down from the
reference surface ``z_top``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoreSampling:
    """Sampling rules of the front model (``params/liquid.toml`` ``[front_model]``), SI units."""

    pore_window: float = 1e-4
    max_pore_radius: float = 1e-4
    freeze_distance: float = 2e-4
    initial_porosity_depth: float = 2.5e-4
    cell_porosity_min: float = 0.0
    cell_porosity_max: float = 0.5

    @classmethod
    def from_params(cls, record):
        """Build from ``params.load_liquid().front_model``."""
        return cls(**{k: getattr(record, k) for k in cls.__dataclass_fields__})


def pore_radius_ahead(cell_z, cell_radius, z_top, depth, rules: PoreSampling = PoreSampling()):
    """Mean inscribed radius [m] of the cells within ``pore_window`` ahead of the front.

    Parameters
    ----------
    cell_z : (M,) array_like
        Cell-centre heights [m] (cells already restricted to the tablet).
    cell_radius : (M,) array_like
        Inscribed radii [m].
    z_top : float
        Height of the reference (top) surface [m].
    depth : float
        Front depth ``L`` [m].
    rules : PoreSampling

    Returns
    -------
    float
        ``r_c`` [m], or ``nan`` if no cell qualifies.
    """
    z = np.asarray(cell_z, float)
    r = np.asarray(cell_radius, float)
    front = z_top - depth
    sel = (z <= front) & (z >= front - rules.pore_window) & (r < rules.max_pore_radius)
    return float(r[sel].mean()) if np.any(sel) else float("nan")


def wetted_porosity(cell_z, cell_porosity, cell_radius, z_top, depth, eps0, rules: PoreSampling = PoreSampling()):
    """Mean porosity [-] of the wetted cells, or ``eps0`` while the front is shallow.

    Parameters
    ----------
    cell_z, cell_porosity, cell_radius : (M,) array_like
        Cell-centre heights [m], porosities [-], inscribed radii [m].
    z_top : float
        Reference surface [m].
    depth : float
        Front depth ``L`` [m].
    eps0 : float
        Initial tablet porosity [-].
    rules : PoreSampling

    Returns
    -------
    float
        ``eps(t)`` [-] (``eps0`` if no cell qualifies).
    """
    if depth <= rules.initial_porosity_depth:
        return float(eps0)
    z = np.asarray(cell_z, float)
    p = np.asarray(cell_porosity, float)
    r = np.asarray(cell_radius, float)
    sel = (
        (z >= z_top - depth)
        & (p >= rules.cell_porosity_min)
        & (p <= rules.cell_porosity_max)
        & (r <= rules.max_pore_radius)
    )
    return float(p[sel].mean()) if np.any(sel) else float(eps0)


class FrontPoreState:
    """``r_c`` with the thesis's freeze near the bottom of the tablet.

    Parameters
    ----------
    thickness : float
        Initial tablet thickness ``h0`` [m].
    rules : PoreSampling
    """

    def __init__(self, thickness, rules: PoreSampling = PoreSampling()):
        self.thickness = float(thickness)
        self.rules = rules
        self.r_c = float("nan")

    def update(self, cell_z, cell_radius, z_top, depth):
        """New ``r_c`` [m]; the last value is kept once ``L > h0 - freeze_distance`` or when no cell qualifies."""
        if depth <= self.thickness - self.rules.freeze_distance or not np.isfinite(self.r_c):
            r = pore_radius_ahead(cell_z, cell_radius, z_top, depth, self.rules)
            if np.isfinite(r):
                self.r_c = r
        return self.r_c
