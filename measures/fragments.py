"""Break-up of the tablet: fragments of the contact graph, released particles, fragment masses and the
disintegration time (the one definition the driver and the analysis share).

A *fragment* is a connected component of the graph whose nodes are particles
and whose edges are real contacts; the *tablet* is the largest fragment; a
*released* particle has no contact at all.  SciPy's ``connected_components``
does the graph work.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def fragment_labels(n, pairs):
    """Component label of each of ``n`` particles given contact index ``pairs`` (C, 2)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return labels


def fragment_summary(n, pairs, material_index=None, n_materials=None, volumes=None):
    """Fragment statistics of a packing.

    Parameters
    ----------
    n : int
        Number of particles.
    pairs : (C, 2) array_like
        Contact index pairs.
    material_index : (n,) array_like of int, optional
        Material of each particle, for released fractions per material.
    n_materials : int, optional
        Number of materials (default: ``max(material_index) + 1``).
    volumes : (n,) array_like, optional
        Particle volumes, to weight the largest-fragment fraction by solid volume.

    Returns
    -------
    dict
        ``fragments`` (count, released singles included), ``largest_fraction`` (the largest
        fragment's share, by number, or by volume if given), ``released_fraction`` (particles without contacts),
        ``released_fraction_by_material`` (list), ``in_largest`` (bool mask), ``labels``.
    """
    labels = fragment_labels(n, pairs)
    w = np.ones(n) if volumes is None else np.asarray(volumes, float)
    sizes = np.bincount(labels, weights=w) if n else np.zeros(0)
    largest = int(np.argmax(sizes)) if n else -1  # largest by number, or by solid volume if given
    in_largest = labels == largest
    degree = np.bincount(np.asarray(pairs, dtype=np.int64).ravel(), minlength=n)
    released = degree == 0
    out = {
        "fragments": int(sizes.size),
        "largest_fraction": float(w[in_largest].sum() / w.sum()) if n else float("nan"),
        "released_fraction": float(released.mean()) if n else float("nan"),
        "in_largest": in_largest,
        "labels": labels,
    }
    if material_index is not None:
        mi = np.asarray(material_index, dtype=np.int64)
        k = n_materials or (int(mi.max()) + 1 if n else 0)
        counts = np.bincount(mi, minlength=k)
        rel = np.bincount(mi[released], minlength=k)
        out["released_fraction_by_material"] = [float(r / c) if c else float("nan") for r, c in zip(rel, counts)]
    return out


def fragment_size_distribution(labels):
    """Sizes (particle counts) of all fragments, largest first."""
    return np.sort(np.bincount(np.asarray(labels)))[::-1]


def mass_fractions(labels, mass):
    """Mass of each fragment over the total, largest first.

    Parameters
    ----------
    labels : (N,) array_like of int
        Fragment label of each particle (:func:`measures.fragments.fragment_labels`).
    mass : (N,) array_like
        Particle masses [kg] (any consistent weight).

    Returns
    -------
    ndarray
        Fractions [-] summing to 1 (empty for no particles).
    """
    m = np.asarray(mass, dtype=float)
    if m.size == 0:
        return np.zeros(0)
    sizes = np.bincount(np.asarray(labels), weights=m)
    return np.sort(sizes[sizes > 0])[::-1] / m.sum()


def first_time_below(t, values, threshold):
    """First time [s] at which ``values`` is below ``threshold`` (NaN if never), linearly interpolated
    between the two rows around the crossing."""
    t, v = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    below = np.flatnonzero(np.isfinite(v) & (v < threshold))
    if below.size == 0:
        return float("nan")
    k = int(below[0])
    if k == 0 or not np.isfinite(v[k - 1]) or v[k - 1] == v[k]:
        return float(t[k])
    return float(t[k - 1] + (t[k] - t[k - 1]) * (v[k - 1] - threshold) / (v[k - 1] - v[k]))
