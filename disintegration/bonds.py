"""Wet bonds: the compaction's adhesive bonds weaken where the liquid has reached them, and break for good.

The thesis's DEM keeps the Luding adhesion of the compact for the whole disintegration, so its tablets
swell but never come apart (section 5.4 names "a different contact model for describing the swelling and
tablet break-up process" as the model's main missing piece).  This module is the opt-in wet-bond model
(``wet_bonds = 1``, issue 22): pure functions of arrays, applied by the driver through the engine.

The model
---------
- **Bonds are made by compaction.**  Every sphere-sphere contact of the compact at the start of the
  disintegration is a bond with the Luding adhesion stiffness ``kc0`` it was made with (the
  ``LudingPhys.kc`` of the contact).  A contact made during the disintegration does not stick
  (``kc = 0``): solid bridges and the plastic flattening that make MCC bonds form under compaction
  pressure (thesis section 1.2), not between particles pushed together in the liquid (assumed).
- **Wetting weakens them.**  A wetted particle's bond factor relaxes from 1 to ``wet_bond_factor``
  with the time constant ``wet_bond_time`` after the front passed its centre::

      w_i(t) = w_wet + (1 - w_wet) exp(-(t - t_i) / tau)      (t >= t_i; 1 before)

  A bond between spheres i and j is as wet as the wetter of the two, ``w_ij = min(w_i, w_j)``, and has
  ``kc = w_ij kc0``.  Luding's tensile limit is ``kc k2 delta_0 / (k2 + kc)`` (``delta_0`` the plastic
  overlap), so it falls with ``kc``; the plastic overlap itself (the contact's flattening) is kept.
- **A broken bond stays broken.**  What breaks it is the ``hold_rule`` (:func:`holding_pairs`;
  ``disintegration/config.py``): its strength falling below the hold force, the relaxed packing pulling on
  it harder than its wet strength (``"static"``), or the pair separating (overlap below zero: Luding's own
  criterion, YADE erases the contact's physics).  If the two touch again, the new contact is one
  made during the disintegration (YADE builds its physics afresh from the materials, whose ``kc`` is 0
  from the start on): it repels and rubs but does not stick.  A bond is therefore recognised by its
  pair *and* its adhesion left (``kc`` > 0 now), so a pair that broke and touched again between two
  updates is not taken for the old bond.  (YADE's ``Interaction.iterBorn`` cannot tell: it is the step
  the collider first saw the two bounding boxes overlap, and 0 for contacts read from a saved state.)

Nothing here is calibrated: the thesis measured no wet bond strength, so ``wet_bond_factor`` and
``wet_bond_time`` are "assumed, see study" (``docs/validation.md``, break-up study).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def wet_factor(t, wet_start, wet_value, time_constant):
    """Bond factor of each particle at time ``t`` [s].

    Parameters
    ----------
    t : float
        Physical time [s].
    wet_start : (N,) array_like
        Time the front passed each particle's centre [s]; ``inf`` or NaN for dry particles.
    wet_value : float
        Factor a fully wetted bond tends to, ``w_wet`` in [0, 1] [-].
    time_constant : float
        ``tau`` [s] of the relaxation from 1 to ``w_wet``; 0 weakens at once.

    Returns
    -------
    (N,) ndarray
        ``w_i`` in [``w_wet``, 1]: 1 for dry particles.
    """
    ts = np.asarray(wet_start, dtype=float)
    age = t - ts
    wet = np.isfinite(ts) & (age >= 0.0)
    out = np.ones(ts.shape)
    if time_constant <= 0.0:
        out[wet] = wet_value
    else:
        out[wet] = wet_value + (1.0 - wet_value) * np.exp(-age[wet] / time_constant)
    return out


def pair_keys(pairs, n):
    """One int64 key per unordered pair ``(i, j)`` of ``n`` particles: ``min * n + max``."""
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return np.minimum(p[:, 0], p[:, 1]) * np.int64(n) + np.maximum(p[:, 0], p[:, 1])


class BondLedger:
    """The compaction's bonds (pair keys and their dry ``kc0``) and the strength each current contact gets.

    Parameters
    ----------
    n : int
        Number of spheres.
    pairs : (M, 2) array_like
        Sphere index pairs of the bonds (the compact's contacts at the start).
    kc0 : (M,) array_like
        Their adhesion stiffness [N/m] as made by the compaction.
    """

    def __init__(self, n, pairs, kc0):
        self.n = int(n)
        keys = pair_keys(pairs, n)
        order = np.argsort(keys)
        self.keys = keys[order]
        self.kc0 = np.asarray(kc0, dtype=float).reshape(-1)[order]
        if np.any(self.kc0 < 0) or not np.all(np.isfinite(self.kc0)):
            raise ValueError("kc0 must be finite and >= 0")

    def compaction_kc0(self, pairs):
        """``kc0`` [N/m] of each pair's compaction bond, whether it still holds or not (0: never bonded)."""
        keys = pair_keys(pairs, self.n)
        if self.keys.size == 0:
            return np.zeros(keys.size)
        at = np.minimum(np.searchsorted(self.keys, keys), self.keys.size - 1)
        return np.where(self.keys[at] == keys, self.kc0[at], 0.0)

    def dry_strength(self, pairs, kc):
        """``kc0`` [N/m] of each current contact: its bond's, or 0 for a contact that is not a bond
        (a pair never bonded, or one whose adhesion is gone: broken and touching again, or weakened to 0).

        Parameters
        ----------
        pairs : (M, 2) array_like
            Current contacts (sphere indices).
        kc : (M,) array_like
            Their adhesion stiffness now [N/m].
        """
        return np.where(np.asarray(kc, dtype=float) > 0.0, self.compaction_kc0(pairs), 0.0)

    def strength(self, pairs, kc, w):
        """Adhesion stiffness [N/m] of each current contact: ``min(w_i, w_j) kc0``, 0 where not a bond.

        Parameters
        ----------
        pairs : (M, 2) array_like
            Current contacts (sphere indices).
        kc : (M,) array_like
            Their adhesion stiffness now [N/m] (0: not a bond any more).
        w : (N,) array_like
            Bond factor of each sphere (:func:`wet_factor`).
        """
        p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        w = np.asarray(w, dtype=float)
        return self.dry_strength(p, kc) * np.minimum(w[p[:, 0]], w[p[:, 1]])

    def intact(self, pairs, kc):
        """How many of the compaction's bonds still hold (in contact, adhesion left), of how many."""
        return int(np.count_nonzero(self.dry_strength(pairs, kc) > 0)), int(np.count_nonzero(self.kc0 > 0))

    def state(self) -> dict:
        """Arrays for a checkpoint (:meth:`from_state` restores)."""
        return {
            "bond_keys": self.keys,
            "bond_kc0_N_m": self.kc0,
            "bond_n": np.array(self.n),
        }

    @classmethod
    def from_state(cls, arrays: dict) -> BondLedger:
        n = int(arrays["bond_n"])
        keys = np.asarray(arrays["bond_keys"], dtype=np.int64)
        pairs = np.stack([keys // n, keys % n], axis=1)
        return cls(n, pairs, arrays["bond_kc0_N_m"])


class BondContacts(NamedTuple):
    """The real sphere-sphere contacts as the wet-bond model sees them (what an engine's ``bonds()`` returns).

    Attributes
    ----------
    pairs : (M, 2) ndarray of int
        Sphere indices.
    kc : (M,) ndarray
        Luding adhesion stiffness now [N/m] (0: no adhesion, not a bond or not one any more).
    k2 : (M,) ndarray
        Luding unloading stiffness [N/m].
    delta0 : (M,) ndarray
        Plastic (force-free) overlap [m], Luding's ``delta_0`` (YADE's ``DeltNull``).
    overlap : (M,) ndarray
        Overlap [m].
    fn : (M,) ndarray
        Normal force [N], positive in compression.
    """

    pairs: np.ndarray
    kc: np.ndarray
    k2: np.ndarray
    delta0: np.ndarray
    overlap: np.ndarray
    fn: np.ndarray

    @property
    def pressed(self) -> np.ndarray:
        """Overlap above the plastic overlap: a compressive elastic force (the first hold rule's test)."""
        return self.overlap > self.delta0


def tensile_strength(kc, k2, delta0):
    """Largest tensile force [N] a Luding contact can carry: where the unloading branch
    ``k2 (delta - delta_0)`` meets the adhesive branch ``-kc delta`` (Luding 2008, Eq. 6; YADE's
    ``Law2_ScGeom_LudingPhys_Basic``), ``kc k2 delta_0 / (k2 + kc)``; 0 without adhesion.

    Parameters
    ----------
    kc, k2 : array_like
        Adhesion and unloading stiffness [N/m].
    delta0 : array_like
        Plastic overlap [m].
    """
    kc, k2, d0 = (np.asarray(a, dtype=float) for a in (kc, k2, delta0))
    den = k2 + kc
    return np.where((kc > 0) & (den > 0), kc * k2 * np.maximum(d0, 0.0) / np.where(den > 0, den, 1.0), 0.0)


def drag_force(viscosity, diameter, speed):
    """Stokes drag [N] of a liquid of ``viscosity`` [Pa s] flowing at ``speed`` [m/s] past a sphere of
    ``diameter`` [m]: ``3 pi mu d v``."""
    return 3.0 * np.pi * viscosity * diameter * speed


def holding_pairs(contacts: BondContacts, hold_force=None):
    """The contacts that hold two particles together.  A particle held by none of its contacts is loose:
    the flow carries it away.

    Parameters
    ----------
    contacts : BondContacts
        The current contacts.
    hold_force : float or None
        ``None``: the first rule (``hold_rule = "pressed"``): a bond with adhesion left (``kc`` > 0) or a
        contact pressed beyond its plastic overlap holds, whatever the forces.  A force [N]: the rule
        ``"force"``: a bond whose :func:`tensile_strength` is at least ``hold_force``, or a contact that
        carries at least ``hold_force`` in compression, holds; a contact within the force-free band of
        Luding's law (overlap between 0 and about ``delta_0``) or with a bond weaker than the flow's pull
        does not.

    Returns
    -------
    (K, 2) ndarray
        The holding pairs.
    """
    p = np.asarray(contacts.pairs, dtype=np.int64).reshape(-1, 2)
    if hold_force is None:
        keep = (np.asarray(contacts.kc, dtype=float) > 0.0) | np.asarray(contacts.pressed, dtype=bool)
    else:
        strong = tensile_strength(contacts.kc, contacts.k2, contacts.delta0) >= hold_force
        keep = strong | (np.asarray(contacts.fn, dtype=float) >= hold_force)
    return p[keep]
