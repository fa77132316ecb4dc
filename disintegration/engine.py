"""What the disintegration loop needs of a DEM code: the :class:`Engine` protocol.

The loop (:mod:`disintegration.driver`) owns the physics - the front, the swelling of each wetted
particle, the mass and inertia rules, relaxation, stop rule, measures and outputs - and talks to
the DEM code only through these calls (the ASE calculator/driver split).  Two engines implement it:
``yade_scripts/yade_engine.py`` (YADE's scene, inside a YADE process) and
``testdata/fake_engine.py`` (pure numpy, for tests of the loop without YADE).

Arrays are indexed by sphere (0..N-1, in the order the engine lists them); SI units throughout.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Engine(Protocol):
    """A DEM scene of N spheres the disintegration loop drives."""

    dt: float
    """DEM time step [s] (settable)."""
    threads: int
    """Threads the engine runs on."""
    kp_max: float
    """Largest plastic stiffness kp [N/m] of the scene's Luding materials (sets the stable step)."""
    version: str
    """Version of the DEM code, for the manifest (`yade_version`)."""

    def material_labels(self) -> list[str]:
        """Material label of each sphere."""

    def positions(self) -> np.ndarray:
        """(N, 3) centres [m]."""

    def radii(self) -> np.ndarray:
        """(N,) radii [m]."""

    def masses(self) -> np.ndarray:
        """(N,) masses the DEM integrates [kg]."""

    def inertia(self) -> np.ndarray:
        """(N, 3) principal moments of inertia the DEM integrates [kg m^2]."""

    def velocities(self) -> np.ndarray:
        """(N, 3) [m/s]."""

    def contacts(self, with_points: bool = False):
        """Real sphere-sphere contacts: ``(pairs (M, 2), normal forces (M, 3) [N], points (M, 3) [m] or None)``;
        the points only ``with_points``."""

    def body_forces(self) -> np.ndarray:
        """(N, 3) resultant force on each sphere [N]."""

    def mean_force(self) -> float:
        """Mean magnitude of the resultant force on the spheres [N]."""

    def unbalanced_force(self) -> float:
        """Mean resultant force over mean contact force [-] (YADE's ``unbalancedForce``)."""

    def run(self, steps: int) -> None:
        """Advance the DEM by ``steps`` steps, waiting for them."""

    def set_mass(self, mass: np.ndarray, inertia: np.ndarray) -> None:
        """Set every sphere's DEM mass (N,) [kg] and inertia (N, 3) [kg m^2]."""

    def resize(self, idx: np.ndarray, radius: np.ndarray, mass_factor=None, inertia_factor=None, inertia=None) -> None:
        """New radii of the spheres ``idx``; their masses times ``mass_factor`` and inertia times
        ``inertia_factor``, or the inertia set to ``inertia`` (each an array over ``idx``, or None)."""

    def redetect(self, far_point) -> None:
        """Make contact detection run at the next step (radius growth alone may not); ``far_point`` [m]
        is a place outside the domain where the engine may park a helper."""

    def stop(self) -> None:
        """Set every velocity and angular velocity to zero."""

    def freeze(self, k: int) -> bool:
        """Block every degree of freedom of sphere ``k`` and stop it; True if it was not frozen yet."""

    def voxel_porosity(self, resolution: int, lo, hi) -> float:
        """Void fraction [-] of the box ``lo``..``hi`` [m] on a ``resolution``-voxel grid."""

    def add_holder(self, z: float, sense: int) -> None:
        """Add a fixed rigid plane at height ``z`` [m] normal to the tablet's axis; ``sense`` +1: the spheres
        are above it (a holder under the back face), -1: below it (against the front face).  Part of the
        saved state."""

    # ---- the relaxation's linear predictor (disintegration.predictor; off by default: relax_predictor)
    def contact_stiffness(self):
        """Real sphere-sphere contacts, the tangent normal stiffness of each and its shear stiffness:
        ``(pairs (M, 2), k (M,) [N/m], ks (M,) [N/m])`` (:func:`disintegration.predictor.luding_tangent_stiffness`
        of the contacts' Luding state; ``ks`` the Luding shear stiffness)."""

    def displace(self, u: np.ndarray) -> None:
        """Move every sphere by ``u`` (N, 3) [m] and stop it (velocities zero)."""

    # ---- the wet-bond model and the removal of fragments (disintegration.bonds; off by default)
    def bonds(self):
        """Real sphere-sphere contacts as the wet-bond model sees them (:class:`disintegration.bonds.BondContacts`:
        pairs, Luding ``kc`` and ``k2``, plastic overlap, overlap, normal force); the engine remembers them for
        :meth:`set_adhesion`."""

    def set_adhesion(self, kc: np.ndarray) -> None:
        """Set the adhesion stiffness [N/m] of the contacts of the last :meth:`bonds` call, in its order."""

    def no_new_adhesion(self) -> None:
        """Contacts made from now on do not stick (adhesion stiffness 0); part of the saved state."""

    def park(self, idx: np.ndarray, positions: np.ndarray) -> None:
        """Move the spheres ``idx`` to ``positions`` (K, 3) [m], stop and freeze them there (a fragment
        carried away); from then on the unbalanced force and :meth:`mean_force` leave them out."""

    def save_state(self, path) -> None:
        """Save the scene to ``path`` (atomically), so that the adapter can load it to resume."""
