"""Loose fill of the die built directly (no gravity pouring): random sequential addition.

Spheres are placed one by one, largest first, at uniformly random positions
inside a cylinder without overlapping those already placed, using a cell grid
for neighbour search.  The fill height is chosen for a target solid fraction
(default 0.30, comfortably below the RSA jamming limit of about 0.38), so the
punches start on a loose, overlap-free bed.
"""

from __future__ import annotations

import math

import numpy as np


def fill_height(radii, die_radius, solid_fraction):
    """Height [m] of a cylinder of radius ``die_radius`` holding the spheres at ``solid_fraction``."""
    v = 4.0 / 3.0 * math.pi * np.sum(np.asarray(radii, float) ** 3)
    return float(v / (solid_fraction * math.pi * die_radius**2))


def random_loose_fill(radii, die_radius, solid_fraction=0.30, z0=0.0, rng=None, max_tries=2000):
    """Overlap-free random positions of spheres in a cylinder (axis z, base at ``z0``).

    Parameters
    ----------
    radii : (N,) array_like
        Sphere radii [m].
    die_radius : float
        Inner radius available to sphere centres plus radii [m].
    solid_fraction : float, optional
        Target solid volume fraction of the fill [-] (< 0.38).
    z0 : float, optional
        Height of the bottom of the fill [m].
    rng : numpy.random.Generator, optional
        Random generator (seeded by the caller for reproducibility).
    max_tries : int, optional
        Attempts per sphere before giving up.

    Returns
    -------
    centres : (N, 3) ndarray
        Positions [m], in the order of ``radii``.
    height : float
        Fill height [m].
    """
    radii = np.asarray(radii, float)
    if not 0.0 < solid_fraction < 0.38:
        raise ValueError(f"solid_fraction must lie in (0, 0.38) for random sequential addition, got {solid_fraction!r}")
    rng = rng or np.random.default_rng()
    height = fill_height(radii, die_radius, solid_fraction)
    r_max = radii.max()
    cell = 2.0 * r_max
    grid: dict[tuple, list[int]] = {}
    centres = np.zeros((radii.size, 3))
    order = np.argsort(-radii, kind="stable")
    for k, i in enumerate(order):
        r = radii[i]
        rho_max = die_radius - r
        if rho_max <= 0 or height < 2 * r:
            raise ValueError("die too small for the particles")
        for _ in range(max_tries):
            rho = rho_max * math.sqrt(rng.uniform())
            phi = rng.uniform(0.0, 2.0 * math.pi)
            p = np.array([rho * math.cos(phi), rho * math.sin(phi), z0 + r + rng.uniform() * (height - 2 * r)])
            key = tuple((p // cell).astype(int))
            ok = True
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        for j in grid.get((key[0] + dx, key[1] + dy, key[2] + dz), ()):
                            d = centres[j] - p
                            if d @ d < (radii[j] + r) ** 2:
                                ok = False
                                break
                        if not ok:
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                centres[i] = p
                grid.setdefault(key, []).append(i)
                break
        else:
            raise RuntimeError(
                f"could not place sphere {k + 1} of {radii.size} after {max_tries} tries; lower solid_fraction"
            )
    return centres, height
