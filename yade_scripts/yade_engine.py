"""YADE's scene as the :class:`disintegration.engine.Engine` the disintegration loop drives.

Imported inside a YADE process only (``yade_scripts/disintegrate.py``).  Reads go through
:class:`yade_scripts.bridge.Spheres` (states and shapes looked up once); writes touch only the
spheres that change.
"""

from __future__ import annotations

import numpy as np
import yade.config
from yade import O, utils
from yade.wrapper import (
    Bo1_Sphere_Aabb,
    Bo1_Wall_Aabb,
    ForceResetter,
    Ig2_Sphere_Sphere_ScGeom,
    Ig2_Wall_Sphere_ScGeom,
    InsertionSortCollider,
    InteractionLoop,
    Ip2_LudingMat_LudingMat_LudingPhys,
    Law2_ScGeom_LudingPhys_Basic,
    NewtonIntegrator,
    Sphere,
)

from disintegration.predictor import luding_tangent_stiffness
from yade_scripts.bridge import (
    Spheres,
    bond_contacts,
    contact_arrays,
    force_collider_rerun,
    luding_contacts,
    save_state,
    sphere_ids,
    vector_rows,
)


def load_scene(state_file: str, fresh: bool) -> None:
    """``O.load`` a state; a fresh start removes every body that is not a sphere (the compact's punches and die)."""
    O.load(str(state_file))
    if fresh:
        for b in list(O.bodies):
            if b is not None and not isinstance(b.shape, Sphere):
                O.bodies.erase(b.id)


def build_engines(damping: float, contact_detection) -> None:
    """The disintegration's engines: Luding contacts, local ``damping``, no gravity (walls: a sample holder)."""
    O.engines = [
        ForceResetter(),
        InsertionSortCollider(
            [Bo1_Sphere_Aabb(aabbEnlargeFactor=contact_detection.aabb_enlarge_factor), Bo1_Wall_Aabb()],
            label="collider",
        ),
        InteractionLoop(
            [
                Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=contact_detection.interaction_detection_factor),
                Ig2_Wall_Sphere_ScGeom(),
            ],
            [Ip2_LudingMat_LudingMat_LudingPhys()],
            [Law2_ScGeom_LudingPhys_Basic()],
        ),
        NewtonIntegrator(damping=damping, gravity=(0, 0, 0), label="newton"),
    ]


class YadeEngine:
    """The spheres of YADE's current scene (``O``) behind the :class:`~disintegration.engine.Engine` calls."""

    def __init__(self):
        self.ids = sphere_ids()
        self.sph = Spheres(self.ids)
        self.kp_max = max(float(m.kp) for m in O.materials if hasattr(m, "kp"))
        # parked spheres (fragments carried away) are not dynamic: YADE's unbalanced force and mean_force skip them
        self.parked = np.array([not O.bodies[int(i)].dynamic for i in self.ids], dtype=bool)
        self.version = yade.config.version

    @property
    def dt(self) -> float:
        return O.dt

    @dt.setter
    def dt(self, value: float) -> None:
        O.dt = float(value)

    @property
    def threads(self) -> int:
        return O.numThreads

    def material_labels(self):
        return [O.bodies[int(i)].material.label for i in self.ids]

    def positions(self):
        return self.sph.positions()

    def radii(self):
        return self.sph.radii()

    def masses(self):
        return self.sph.masses()

    def inertia(self):
        return vector_rows([st.inertia for st in self.sph.states])

    def velocities(self):
        return self.sph.velocities()

    def contacts(self, with_points=False):
        if with_points:
            pairs, points, fn, _, _ = contact_arrays(self.ids)
            return pairs, fn, points
        pairs, fn = self.sph.contacts()
        return pairs, fn, None

    def body_forces(self):
        return vector_rows([O.forces.f(int(i)) for i in self.ids])

    def mean_force(self):
        return self.sph.mean_force(self.parked if self.parked.any() else None)

    def unbalanced_force(self):
        return float(utils.unbalancedForce())

    def run(self, steps):
        """``steps`` DEM steps, in this thread.  ``O.run(n, True)`` returns only at a tick of YADE's wait loop,
        about 40 ms here (``make bench-step-call``), which on a small tablet is most of a 25-step relaxation
        chunk; ``O.step()`` runs the same engines synchronously, step for step the same."""
        step = O.step
        for _ in range(int(steps)):
            step()

    def set_mass(self, mass, inertia):
        for k, st in enumerate(self.sph.states):
            st.mass = float(mass[k])
            st.inertia = tuple(float(v) for v in inertia[k])

    def resize(self, idx, radius, mass_factor=None, inertia_factor=None, inertia=None):
        states, shapes = self.sph.states, self.sph.shapes
        for j, k in enumerate(idx):
            st = states[k]
            shapes[k].radius = float(radius[j])
            if mass_factor is not None:
                st.mass = float(st.mass * mass_factor[j])
            if inertia_factor is not None:
                st.inertia = st.inertia * float(inertia_factor[j])
            if inertia is not None:
                st.inertia = tuple(float(v) for v in inertia[j])

    def redetect(self, far_point):
        force_collider_rerun(far_point)

    def stop(self):
        self.sph.stop()

    def freeze(self, k):
        st = self.sph.states[int(k)]
        if st.blockedDOFs == "xyzXYZ":
            return False
        st.blockedDOFs = "xyzXYZ"
        st.vel = (0, 0, 0)
        st.angVel = (0, 0, 0)
        return True

    def contact_stiffness(self):
        pairs, v = luding_contacts(self.ids, self.sph.index)
        return pairs, luding_tangent_stiffness(*v[:, :5].T), v[:, 5].copy()

    def displace(self, u):
        for st, d in zip(self.sph.states, np.asarray(u, float)):
            p = st.pos
            st.pos = (p[0] + d[0], p[1] + d[1], p[2] + d[2])
        self.sph.stop()

    def bonds(self):
        contacts, self._bond_phys = bond_contacts(self.ids, self.sph.index)
        return contacts

    def set_adhesion(self, kc):
        if len(kc) != len(self._bond_phys):
            raise ValueError(f"{len(kc)} adhesion values for the {len(self._bond_phys)} contacts of the last bonds()")
        for ph, k in zip(self._bond_phys, kc):
            ph.kc = float(k)

    def no_new_adhesion(self):
        # Ip2_LudingMat_LudingMat_LudingPhys copies the materials' kc into each new contact (2/(1/a+1/b), 0 if both
        # are 0); contacts that exist already keep their own kc
        for m in {id(O.bodies[int(i)].material): O.bodies[int(i)].material for i in self.ids}.values():
            m.kc = 0.0

    def park(self, idx, positions):
        for j, k in enumerate(idx):
            # its contacts go now: left alone they would stay real until the next step's geometry
            for i in list(O.interactions.withBody(int(self.ids[int(k)]))):
                O.interactions.erase(i.id1, i.id2)
            st = self.sph.states[int(k)]
            st.pos = tuple(float(v) for v in positions[j])
            st.blockedDOFs = "xyzXYZ"
            st.vel = (0, 0, 0)
            st.angVel = (0, 0, 0)
            # out of the residual of the relaxation: zero-force spheres would dilute YADE's unbalanced force
            O.bodies[int(self.ids[int(k)])].dynamic = False
            self.parked[int(k)] = True

    def add_holder(self, z, sense):
        # the compact's tooling material (its punches'); sphere-wall Luding contacts are linear springs of kp
        # with friction, no adhesion (yade-notes)
        mat = next((m for m in O.materials if m.label == "tooling"), O.bodies[int(self.ids[0])].material)
        O.bodies.append(utils.wall((0, 0, float(z)), axis=2, sense=int(sense), material=mat))

    def voxel_porosity(self, resolution, lo, hi):
        return float(utils.voxelPorosity(int(resolution), tuple(lo), tuple(hi)))

    def save_state(self, path):
        save_state(path)
