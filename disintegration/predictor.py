"""A linear predictor for the quasi-static relaxation: one sparse solve on the contact network.

After an update has grown the wetted spheres, the packing is out of balance, and the relaxation
(:meth:`disintegration.driver.Driver._relax`) damps it back to rest with explicit DEM steps, a few
elastic wave crossings of the tablet (200-500 steps an update, issue 19).  The predictor moves every
sphere first by the displacement that balances the forces of a linearised network of normal springs,

    K u = F,        K = sum over contacts c = (i, j) of k_c n_c n_c^T on the (i, j) block Laplacian,

with ``F`` the spheres' net forces after the growth and ``k_c`` the tangent normal stiffness of each
Luding contact (:func:`luding_tangent_stiffness`), so that the DEM only has to remove what the
linearisation leaves: tangential forces, the change of a contact's branch, contacts made or lost.
The relaxation's own convergence test is unchanged, so the predictor changes the number of DEM steps,
not the criterion a relaxed packing meets.  An option (``relax_predictor``), measured before it is a
default.

With the contacts' tangential stiffness (``ks``) the network also carries shear (``relax_predictor =
"linear_shear"``; added after the normal-only predictor's 0.1-scale scan had moved the front-face curve by 3 %
RMSE). Normal springs alone leave mechanisms (rigid motion of the floating tablet, spheres held by fewer than
four contacts, sliding): a diagonal shift of ``shift`` times each sphere's own stiffness (and a tiny
one for spheres without contacts) keeps ``K`` regular and those modes' displacements small, and each
displacement is capped at ``max_step`` times the sphere's radius.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve


def luding_tangent_stiffness(k1, k2, kc, delta_null, overlap):
    """Tangent normal stiffness [N/m] of Luding contacts at their present overlap.

    The branch the force is on (YADE's ``Law2_ScGeom_LudingPhys_Basic``, Luding 2008): the plastic loading
    branch ``k1 delta`` where ``k2 (delta - delta_null) >= k1 delta``, else the elastic un/reloading branch
    ``k2 (delta - delta_null)`` while it is above the adhesive limit ``-kc delta``; on that limit the tangent
    (``-kc``) would make the network unstable, and 0 is used.

    Parameters
    ----------
    k1, k2, kc : array_like
        Loading, un/reloading and adhesive stiffness of each contact [N/m].
    delta_null : array_like
        Plastic overlap at zero force of each contact [m].
    overlap : array_like
        Present overlap of each contact [m].

    Returns
    -------
    ndarray
        Tangent stiffness per contact [N/m], >= 0.
    """
    k1, k2, kc, d0, d = (np.asarray(x, float) for x in (k1, k2, kc, delta_null, overlap))
    elastic = k2 * (d - d0)
    return np.where(elastic >= k1 * d, k1, np.where(elastic > -kc * d, k2, 0.0))


def network_matrix(positions, pairs, stiffness, shift=1e-3, shear_stiffness=None):
    """The linearised spring network's stiffness matrix (3N x 3N, CSC) [N/m]: per contact the block
    ``k_n n n^T + k_t (I - n n^T)`` (normal springs, and tangential springs where ``shear_stiffness`` is given).

    Parameters
    ----------
    positions : (N, 3) array_like
        Sphere centres [m].
    pairs : (M, 2) array_like of int
        Contacting spheres (indices into ``positions``).
    stiffness : (M,) array_like
        Tangent normal stiffness of each contact [N/m].
    shift : float
        Diagonal shift, relative to each sphere's own stiffness (the trace of its diagonal block / 3) [-];
        spheres without contacts get ``shift`` times the mean contact stiffness.
    shear_stiffness : (M,) array_like, optional
        Tangential stiffness of each contact [N/m] (Luding ``ks``); without it sliding is a mechanism of the
        network, held only by the shift.
    """
    x = np.asarray(positions, float)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    k = np.asarray(stiffness, float)
    n_sph = len(x)
    d = x[pairs[:, 1]] - x[pairs[:, 0]]
    n = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    nn = n[:, :, None] * n[:, None, :]
    block = k[:, None, None] * nn  # (M, 3, 3)
    if shear_stiffness is not None:
        block = block + np.asarray(shear_stiffness, float)[:, None, None] * (np.eye(3)[None] - nn)
    i, j = pairs[:, 0], pairs[:, 1]
    a = np.arange(3)
    rows, cols, vals = [], [], []
    for p, q, sign in ((i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)):
        rows.append((3 * p[:, None, None] + a[None, :, None]).repeat(3, axis=2).ravel())
        cols.append((3 * q[:, None, None] + a[None, None, :]).repeat(3, axis=1).ravel())
        vals.append(sign * block.ravel())
    own = np.bincount(i, weights=k, minlength=n_sph) + np.bincount(j, weights=k, minlength=n_sph)
    floor = shift * (k.mean() if k.size else 1.0)
    diag = np.repeat(np.maximum(shift * own / 3.0, floor), 3)
    rows.append(np.arange(3 * n_sph))
    cols.append(np.arange(3 * n_sph))
    vals.append(diag)
    m = sparse.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n_sph, 3 * n_sph)
    )
    return m.tocsc()


def equilibrium_displacement(
    positions, pairs, stiffness, forces, radii, shift=1e-3, max_step=0.1, shear_stiffness=None
):
    """Displacements [m] that balance ``forces`` on the linearised network: ``K u = F``, each capped.

    Parameters
    ----------
    positions : (N, 3) array_like
        Sphere centres [m].
    pairs, stiffness
        Contacts and their tangent normal stiffness [N/m] (:func:`network_matrix`).
    forces : (N, 3) array_like
        Net force on each sphere [N] (contact forces; no body force in the disintegration scene).
    radii : (N,) array_like
        Sphere radii [m], for the cap.
    shift : float
        Diagonal shift (:func:`network_matrix`) [-].
    max_step : float
        Largest displacement of a sphere, relative to its radius [-].
    shear_stiffness : (M,) array_like, optional
        Tangential stiffness of each contact [N/m] (:func:`network_matrix`).

    Returns
    -------
    (N, 3) ndarray
        Displacement of each sphere [m].
    """
    f = np.asarray(forces, float).reshape(-1, 3)
    if not np.abs(f).max(initial=0.0) > 0:
        return np.zeros_like(f)
    k_mat = network_matrix(positions, pairs, stiffness, shift, shear_stiffness)
    u = spsolve(k_mat, f.ravel()).reshape(-1, 3)
    cap = max_step * np.asarray(radii, float)
    norm = np.linalg.norm(u, axis=1)
    scale = np.where(norm > cap, cap / np.maximum(norm, 1e-300), 1.0)
    return u * scale[:, None]
