"""Front-face and back-face probe particles, the DEM analogue of the terahertz measurement (Appendix A.2).

The thesis follows the mean height of the particles in the top layer (centre
within one D50 of the highest centre, within ``front_halfwidth`` = 3 D50 of the
tablet axis in x and y) and of the bottom layer (within ``back_halfwidth`` = 5 D50).
Swelling is the rise of the front-face probe mean; it must be measured only on
probes still attached to the tablet (the largest fragment), never on particles
that have flown off.
"""

from __future__ import annotations

import numpy as np


def select_probes(positions, d50, front_halfwidth=3.0, back_halfwidth=5.0, layer=1.0, attached=None):
    """Indices of the front-face (top) and back-face (bottom) probe particles.

    Parameters
    ----------
    positions : (N, 3) array_like
        Particle centres [m]; the tablet axis is along z through x = y = 0.
    d50 : float
        Median diameter used as the length unit [m] (PH101's in the thesis).
    front_halfwidth, back_halfwidth : float
        Half-width of the square probe windows in x and y [D50] (thesis: 3 and 5).
    layer : float
        Thickness of the probe layer below the top / above the bottom centre [D50].
    attached : (N,) array_like of bool, optional
        Particles of the connected tablet; only these are probes, and the top and
        bottom centres are theirs (a sphere knocked off the tablet at ejection and
        resting above it would otherwise be the whole top layer).

    Returns
    -------
    front, back : ndarray of int
    """
    p = np.asarray(positions, float)
    ok = np.ones(len(p), bool) if attached is None else np.asarray(attached, bool)
    z_max, z_min = p[ok, 2].max(), p[ok, 2].min()

    def window(half):
        return ok & (np.abs(p[:, 0]) <= half * d50) & (np.abs(p[:, 1]) <= half * d50)

    front = np.flatnonzero(window(front_halfwidth) & (p[:, 2] >= z_max - layer * d50))
    back = np.flatnonzero(window(back_halfwidth) & (p[:, 2] <= z_min + layer * d50))
    return front, back


def probe_height(positions, probes, attached=None):
    """Mean z [m] of the probe particles still attached (``attached`` mask over all particles), nan if none."""
    p = np.asarray(positions, float)
    idx = np.asarray(probes, dtype=np.int64)
    if attached is not None:
        idx = idx[np.asarray(attached, bool)[idx]]
    return float(p[idx, 2].mean()) if idx.size else float("nan")


def still_attached(probes, attached, lost):
    """Probe mask of the probes attached now and never detached before; updates ``lost`` in place.

    A probe that has left the tablet is out for good: a loose particle that
    touches the tablet again has moved on its own (it hovered off the face),
    and letting it back in makes one-update spikes in the face swelling.

    Parameters
    ----------
    probes : array_like of int
        Indices of the probe particles.
    attached : (N,) array_like of bool
        Particles of the connected tablet now.
    lost : (len(probes),) ndarray of bool
        Probes that have left the tablet at some earlier update (updated).

    Returns
    -------
    (N,) ndarray of bool
        ``attached`` with every lost probe cleared, for :func:`probe_displacement`.
    """
    idx = np.asarray(probes, dtype=np.int64)
    att = np.asarray(attached, bool).copy()
    lost |= ~att[idx]
    att[idx[lost]] = False
    return att


def probe_displacement(positions, probes, z0, attached=None):
    """Mean z displacement [m] of the probe particles still attached, nan if none.

    Averaging each probe's own displacement ``z - z0`` rather than the probe
    heights keeps the curve continuous when a probe leaves the tablet: the
    probes of a layer differ in height by up to a particle diameter, so the
    mean *height* steps by up to that over the number of probes whenever the
    attached set changes, while their displacements hardly differ.  (The
    one-update spikes of the 400-sphere demo came from loose probes touching
    the face again; :func:`still_attached` keeps those out.)

    Parameters
    ----------
    positions : (N, 3) array_like
        Particle centres now [m].
    probes : array_like of int
        Indices of the probe particles.
    z0 : array_like
        Their heights at the start, one per probe [m].
    attached : (N,) array_like of bool, optional
        Particles of the connected tablet.
    """
    p = np.asarray(positions, float)
    idx = np.asarray(probes, dtype=np.int64)
    dz = p[idx, 2] - np.asarray(z0, float)
    if attached is not None:
        dz = dz[np.asarray(attached, bool)[idx]]
    return float(dz.mean()) if dz.size else float("nan")


def centroid_z(positions, masses=None):
    """Height [m] of the centroid of the particle centres, unweighted or weighted by ``masses`` [kg].

    A relaxed packing is in equilibrium wherever it sits, so the height of a
    free tablet as a whole is set by the relaxation's numerics, not by the
    physics; the drift of these centroids over a run says how much of a face's
    displacement is rigid motion (``campaigns.validation.rigid_drift``).
    """
    z = np.asarray(positions, float).reshape(-1, 3)[:, 2]
    if masses is None:
        return float(z.mean())
    m = np.asarray(masses, float)
    return float(np.sum(m * z) / np.sum(m))
