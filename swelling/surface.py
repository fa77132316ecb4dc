"""Available wetted surface of particles in a compact, ``f_w`` (thesis Eq. 5.6-5.9).

A particle bonded to its neighbours exposes only part of its surface to the
liquid.  For every contact the cap of sphere ``i`` cut off by the contact plane
has height ``h = r_i - |x_i - x_c|`` (``x_c`` the contact point) and area
``A_cap = 2 pi r_i h`` (Eq. 5.8-5.9); ``f_w = 1 - sum(A_cap) / (4 pi r_i^2)``
(Eq. 5.6-5.7; the thesis prints ``A_p = 4 pi r_p``, a typo for the sphere area).

Caps are clipped at zero (a contact point outside the sphere removes nothing)
and ``f_w`` is clipped to ``[0, 1]``: heavily overlapped particles whose caps
add up to more than the sphere area get ``f_w = 0``.

``thesis_rules=True`` reproduces the two extra rules of the Appendix A.2
scripts instead of the final clip:

* ``f_w`` is halved (once) for particles whose centre lies within
  ``edge_width`` (4 mean radii by default) of a face of the packing's
  axis-aligned bounding box (of the sphere surfaces, as ``aabbExtrema``), and
* negative values are replaced by the mean of the positive ones.

The appendix loop also runs over ``range(len(interactions) - 1)``, silently
skipping each particle's last contact; that is a bug and is not reproduced.
"""

from __future__ import annotations

import numpy as np


def cap_heights(centres, radii, ids, contact_points):
    """Cap heights of both particles of every contact (Eq. 5.9).

    Parameters
    ----------
    centres : (N, 3) array_like
        Particle centres [m], indexed by particle id.
    radii : (N,) array_like
        Particle radii [m].
    ids : (C, 2) array_like of int
        Particle ids of each contact.
    contact_points : (C, 3) array_like
        Contact points [m].

    Returns
    -------
    (C, 2) ndarray
        ``h = r - |x - x_c|`` [m] for each side, clipped at 0.
    """
    centres = np.asarray(centres, float)
    radii = np.asarray(radii, float)
    ids = np.asarray(ids, dtype=np.int64).reshape(-1, 2)
    cp = np.asarray(contact_points, float).reshape(-1, 3)
    if ids.shape[0] != cp.shape[0]:
        raise ValueError(f"{ids.shape[0]} contact id pairs but {cp.shape[0]} contact points")
    dist = np.linalg.norm(centres[ids] - cp[:, None, :], axis=2)
    return np.maximum(radii[ids] - dist, 0.0)


def cap_area_sum(centres, radii, ids, contact_points):
    """Sum of contact-cap areas ``sum 2 pi r h`` per particle (Eq. 5.7-5.8) [m^2]."""
    radii = np.asarray(radii, float)
    ids = np.asarray(ids, dtype=np.int64).reshape(-1, 2)
    h = cap_heights(centres, radii, ids, contact_points)
    areas = 2.0 * np.pi * radii[ids] * h
    return np.bincount(ids.ravel(), weights=areas.ravel(), minlength=radii.size)


def available_surface_fraction(centres, radii, ids, contact_points, thesis_rules=False, edge_width=None):
    """Available-surface fraction ``f_w`` of every particle (Eq. 5.6-5.9).

    Parameters
    ----------
    centres : (N, 3) array_like
        Particle centres [m].
    radii : (N,) array_like
        Particle radii [m].
    ids : (C, 2) array_like of int
        Particle indices (0..N-1) of the two sides of each contact.
    contact_points : (C, 3) array_like
        Contact points [m].
    thesis_rules : bool, optional
        Apply the Appendix A.2 rules (halving near the bounding box, negative
        values replaced by the mean of the positive ones) instead of clipping
        to ``[0, 1]``.  See the module docstring.
    edge_width : float, optional
        Distance from the bounding box within which ``thesis_rules`` halves
        ``f_w`` [m]; default 4 mean radii.

    Returns
    -------
    (N,) ndarray
        ``f_w`` [-].
    """
    centres = np.asarray(centres, float)
    radii = np.asarray(radii, float)
    if centres.shape != (radii.size, 3):
        raise ValueError(f"centres must have shape ({radii.size}, 3), got {centres.shape}")
    raw = 1.0 - cap_area_sum(centres, radii, ids, contact_points) / (4.0 * np.pi * radii**2)
    if not thesis_rules:
        return np.clip(raw, 0.0, 1.0)
    if edge_width is None:
        edge_width = 4.0 * radii.mean()
    # the scripts use utils.aabbExtrema(): the box of the sphere surfaces, not of the centres
    lo = (centres - radii[:, None]).min(axis=0)
    hi = (centres + radii[:, None]).max(axis=0)
    near = np.any((centres - edge_width < lo) | (centres + edge_width > hi), axis=1)
    fw = np.where(near, raw / 2.0, raw)
    positive = fw > 0
    if np.any(fw < 0) and np.any(positive):
        fw = np.where(fw < 0, fw[positive].mean(), fw)
    return fw
