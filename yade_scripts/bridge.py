"""YADE <-> numpy: read the scene into arrays and write portable snapshots.

Imported by the scripts in ``yade_scripts/`` (inside a YADE process only).
The snapshot NPZ needs no YADE to read: positions, radii, material ids and
names, masses, velocities, and every real sphere-sphere contact with its
points, normal and shear forces and overlap.
"""

from __future__ import annotations

import numpy as np
from yade import O, utils
from yade.wrapper import Sphere

from compaction.control import cylinder_porosity
from disintegration.bonds import BondContacts
from measures.fragments import fragment_summary
from measures.voxels import box_outside_fraction, porosity_inside_cylinder
from runfolder.files import atomic_path, write_npz


def sphere_ids():
    """Ids of all sphere bodies, in body order."""
    return np.array([b.id for b in O.bodies if b is not None and isinstance(b.shape, Sphere)], dtype=np.int64)


def vector_rows(vectors):
    """(N, 3) array of YADE Vector3s (indexing them is ~6x faster than ``tuple(v)``)."""
    return np.array([(v[0], v[1], v[2]) for v in vectors], dtype=float).reshape(-1, 3)


def _index_of(ids):
    """Lookup table body id -> position in ``ids`` (-1 for bodies not in it)."""
    ids = np.asarray(ids, dtype=np.int64)
    table = np.full(max(len(O.bodies), int(ids.max(initial=-1)) + 1), -1, dtype=np.int64)
    table[ids] = np.arange(ids.size)
    return table


def sphere_arrays(ids=None):
    """Positions (N, 3) [m], radii (N,) [m], material ids (N,), masses (N,) [kg] of the spheres."""
    ids = sphere_ids() if ids is None else ids
    bodies = [O.bodies[int(i)] for i in ids]
    states = [b.state for b in bodies]
    pos = vector_rows([s.pos for s in states])
    rad = np.array([b.shape.radius for b in bodies], dtype=float)
    mat = np.array([b.material.id for b in bodies], dtype=np.int64)
    mass = np.array([s.mass for s in states], dtype=float)
    return pos, rad, mat, mass


class Spheres:
    """Fast repeated access to a fixed set of sphere bodies (their states and shapes are looked up once).

    Valid while none of the bodies is erased (appending and erasing other bodies, as
    :func:`force_collider_rerun` does, is fine).  About 6x faster than :func:`sphere_arrays`
    per call on a 3,800-sphere compact, which matters in loops that read the scene every update.
    """

    def __init__(self, ids):
        self.ids = np.asarray(ids, dtype=np.int64)
        bodies = [O.bodies[int(i)] for i in self.ids]
        self.states = [b.state for b in bodies]
        self.shapes = [b.shape for b in bodies]
        self.index = _index_of(self.ids)

    def positions(self):
        """(N, 3) [m]."""
        return vector_rows([s.pos for s in self.states])

    def radii(self):
        """(N,) [m]."""
        return np.array([s.radius for s in self.shapes], dtype=float)

    def masses(self):
        """(N,) [kg] (what DEM integrates)."""
        return np.array([s.mass for s in self.states], dtype=float)

    def velocities(self):
        """(N, 3) [m/s]."""
        return vector_rows([s.vel for s in self.states])

    def mean_force(self, skip=None):
        """Mean magnitude of the resultant force on these spheres [N] (the numerator of YADE's unbalanced force),
        without those where the boolean mask ``skip`` is set (spheres YADE's unbalanced force skips too)."""
        f = np.linalg.norm(vector_rows([O.forces.f(int(i), True) for i in self.ids]), axis=1)
        if skip is not None:
            f = f[~np.asarray(skip, bool)]
        return float(f.mean()) if len(f) else 0.0

    def stop(self):
        """Set every velocity and angular velocity to zero."""
        for s in self.states:
            s.vel = (0.0, 0.0, 0.0)
            s.angVel = (0.0, 0.0, 0.0)

    def contacts(self):
        """Real contacts between these spheres: index pairs (M, 2) and normal forces (M, 3) [N]."""
        return contact_pairs_forces(self.ids, self.index)


def _real_contacts(ids, index, fields):
    """Real interactions among ``ids``: their ids, and ``fields(interaction)`` rows, as arrays."""
    index = _index_of(ids) if index is None else index
    inter = O.interactions.all(True)
    if not inter:
        return np.zeros((0, 2), dtype=np.int64), np.zeros((0, 0))
    id12 = np.array([(i.id1, i.id2) for i in inter], dtype=np.int64)
    k = np.where(id12 < index.size, index[np.minimum(id12, index.size - 1)], -1)
    keep = np.flatnonzero((k >= 0).all(axis=1))
    values = np.array([fields(inter[int(j)]) for j in keep], dtype=float).reshape(keep.size, -1)
    return k[keep], values


def bond_contacts(ids, index):
    """Real sphere-sphere contacts for the wet-bond model: a :class:`disintegration.bonds.BondContacts` of index
    pairs into ``ids`` with each contact's Luding ``kc`` and ``k2`` [N/m], plastic overlap ``DeltNull`` and
    overlap [m] and normal force [N] (positive in compression), and the contacts' ``LudingPhys`` objects (to
    set ``kc`` on)."""
    inter = O.interactions.all(True)
    if not inter:
        z = np.zeros(0)
        return BondContacts(np.zeros((0, 2), dtype=np.int64), z, z, z, z, z), []
    id12 = np.array([(i.id1, i.id2) for i in inter], dtype=np.int64)
    k = np.where(id12 < index.size, index[np.minimum(id12, index.size - 1)], -1)
    keep = np.flatnonzero((k >= 0).all(axis=1))
    chosen = [inter[int(j)] for j in keep]
    phys = [i.phys for i in chosen]
    v = np.array(
        [
            (p.kc, p.k2, p.DeltNull, i.geom.penetrationDepth, p.normalForce.dot(i.geom.normal))
            for i, p in zip(chosen, phys)
        ],
        dtype=float,
    ).reshape(-1, 5)
    return BondContacts(k[keep].reshape(-1, 2), v[:, 0], v[:, 1], v[:, 2], v[:, 3], v[:, 4]), phys


def luding_contacts(ids, index):
    """Real sphere-sphere contacts: index pairs into ``ids`` and each contact's Luding ``k1``, ``k2``, ``kc``
    [N/m], plastic overlap ``DeltNull`` [m], overlap [m] and shear stiffness ``ks`` [N/m], as columns (M, 6)."""

    def row(i):
        p = i.phys
        return (p.k1, p.k2, p.kc, p.DeltNull, i.geom.penetrationDepth, p.ks)

    pairs, v = _real_contacts(ids, index, row)
    return pairs.reshape(-1, 2), v.reshape(-1, 6)


def contact_pairs_forces(ids=None, index=None):
    """Real sphere-sphere contacts: index pairs into ``ids`` and normal forces [N]
    (a lighter :func:`contact_arrays`)."""
    ids = sphere_ids() if ids is None else ids

    def normal(i):
        f = i.phys.normalForce
        return (f[0], f[1], f[2])

    pairs, fn = _real_contacts(ids, index, normal)
    return pairs.reshape(-1, 2), fn.reshape(-1, 3)


def contact_arrays(ids=None):
    """Real sphere-sphere contacts: index pairs into ``ids``, contact points, normal/shear forces, overlaps."""
    ids = sphere_ids() if ids is None else ids

    def row(i):
        c, f, s = i.geom.contactPoint, i.phys.normalForce, i.phys.shearForce
        return (c[0], c[1], c[2], f[0], f[1], f[2], s[0], s[1], s[2], i.geom.penetrationDepth)

    pairs, v = _real_contacts(ids, None, row)
    v = v.reshape(-1, 10)
    return pairs.reshape(-1, 2), v[:, 0:3].copy(), v[:, 3:6].copy(), v[:, 6:9].copy(), v[:, 9].copy()


def write_snapshot(path, material_names, extra=None):
    """Write the spheres and their contacts to ``path`` (NPZ, atomically); returns the arrays written."""
    ids = sphere_ids()
    pos, rad, mat, mass = sphere_arrays(ids)
    pairs, points, fn, fs, overlap = contact_arrays(ids)
    vel = vector_rows([O.bodies[int(i)].state.vel for i in ids])
    data = dict(
        body_id=ids,
        position_m=pos,
        radius_m=rad,
        material_id=mat,
        material_names=np.array(material_names),
        mass_kg=mass,
        velocity_m_s=vel,
        contact_pair=pairs,
        contact_point_m=points,
        contact_normal_force_N=fn,
        contact_shear_force_N=fs,
        contact_overlap_m=overlap,
        time_s=np.array(O.time),
        iteration=np.array(O.iter),
    )
    if extra:
        data.update({k: np.asarray(v) for k, v in extra.items()})
    write_npz(path, data)
    return data


STATE_SUFFIXES = (".xml.bz2", ".xml.gz", ".yade.gz", ".xml", ".yade")


def save_state(path):
    """``O.save`` to ``path`` atomically (the extension picks the format: .xml, .xml.bz2, .yade.gz)."""
    path = str(path)
    suffix = next((s for s in STATE_SUFFIXES if path.endswith(s)), None)
    if suffix is None:
        raise ValueError(f"state file {path!r} must end with one of {STATE_SUFFIXES}")
    with atomic_path(path, suffix=suffix) as tmp:
        O.save(str(tmp))


def force_collider_rerun(far_point):
    """Make YADE's collider run at the next step.

    ``InsertionSortCollider`` reruns only when a body moved more than its
    Verlet distance or the number of bodies changed; radius growth alone never
    triggers it, so two spheres grown into each other get no interaction
    (``tests/test_disintegration_yade.py`` shows both).  Appending a helper body
    (mask 0, at ``far_point``) and erasing it again changes the count.
    """
    helper = O.bodies.append(utils.sphere(tuple(float(v) for v in far_point), 1e-9))
    O.bodies[helper].mask = 0
    O.bodies.erase(helper)


OUTERMOST_RANK = 3
"""The tablet's box faces sit at the surface of the 3rd-outermost sphere on each side."""


def tablet_porosity(ids, d50, shrink_d50, resolution):
    """Porosity of the tablet: the largest group of spheres joined by sphere-sphere contacts.

    The measuring box is the thesis's (the tablet's extent shrunk by ``shrink_d50`` D50 on each
    side) except that each face sits at the :data:`OUTERMOST_RANK`-th outermost sphere surface:
    one sphere pushed out of the tablet's edge at ejection, still touching it, widened a
    400-sphere tablet's box by 30 um on one side and added 3 points of (empty-corner) voxel
    porosity.  Spheres outside the largest contact group are left out altogether.

    Parameters
    ----------
    ids : array of int
        Sphere body ids.
    d50 : float
        Main material's D50 [m] (the box is shrunk by ``shrink_d50 * d50`` on each side).
    shrink_d50 : float
        Box shrink in D50 [-] (thesis: 2).
    resolution : int
        ``voxelPorosity`` resolution.

    Returns
    -------
    dict
        ``porosity_voxel`` (``voxelPorosity`` in the shrunk box of the tablet), ``porosity_in_cylinder``
        (the same with the box's corners outside the cylindrical tablet removed, the porosity inside
        the tablet; ``box_outside_fraction`` is their share of the box), ``porosity_cylinder``
        (``1 - V_spheres / (pi R^2 H)`` of the tablet), ``tablet_radius_m``, ``tablet_height_m``,
        ``detached_spheres`` (spheres outside the largest group).
    """
    pos, rad, _, _ = sphere_arrays(ids)
    pairs, _ = contact_pairs_forces(ids)
    keep = fragment_summary(len(ids), pairs)["in_largest"]
    p, r = pos[keep], rad[keep]
    # each face of the box at the OUTERMOST_RANK-th outermost sphere surface, not the outermost
    k = min(OUTERMOST_RANK, len(r)) - 1
    lo = np.sort(p - r[:, None], axis=0)[k]
    hi = np.sort(p + r[:, None], axis=0)[::-1][k]
    start, end = lo + shrink_d50 * d50, hi - shrink_d50 * d50
    eps_vox = (
        float(utils.voxelPorosity(int(resolution), tuple(start), tuple(end))) if np.all(end > start) else float("nan")
    )
    r_tab = float(np.sort(np.hypot(p[:, 0], p[:, 1]) + r)[::-1][k])
    h_tab = float(hi[2] - lo[2])
    eps_cyl = cylinder_porosity(float(np.sum(4.0 / 3.0 * np.pi * r**3)), r_tab, h_tab)
    # the box's corners outside the cylindrical tablet (axis on the die's, radius r_tab) are void, not pore
    outside = box_outside_fraction(start, end, (0.0, 0.0), r_tab, 2001) if np.all(end > start) else float("nan")
    return {
        "porosity_voxel": eps_vox,
        "porosity_in_cylinder": porosity_inside_cylinder(eps_vox, outside),
        "box_outside_fraction": outside,
        "porosity_cylinder": eps_cyl,
        "tablet_radius_m": r_tab,
        "tablet_height_m": h_tab,
        "detached_spheres": int((~keep).sum()),
    }


def check_threads(requested, log):
    """Log a warning when the run asked for another thread count than the one YADE started with."""
    if O.numThreads != requested:
        log(
            f"WARNING: threads = {requested} requested but YADE runs {O.numThreads} thread(s); YADE fixes it at "
            "start-up: yade -j N, yade-batch --job-threads N or a !OMP_NUM_THREADS column"
        )
