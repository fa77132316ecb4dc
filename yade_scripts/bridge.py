"""YADE <-> numpy: read the scene into arrays and write portable snapshots.

Imported by the scripts in ``yade_scripts/`` (inside a YADE process only).
The snapshot NPZ needs no YADE to read: positions, radii, material ids and
names, masses, velocities, and every real sphere-sphere contact with its
points, normal and shear forces and overlap.
"""

from __future__ import annotations

import time

import numpy as np
from yade import O, utils
from yade.wrapper import Sphere

from analysis.fragments import fragment_summary
from compaction.control import cylinder_porosity
from analysis.outputs import atomic_path


def sphere_ids():
    """Ids of all sphere bodies, in body order."""
    return np.array([b.id for b in O.bodies if b is not None and isinstance(b.shape, Sphere)], dtype=np.int64)


def sphere_arrays(ids=None):
    """Positions (N, 3) [m], radii (N,) [m], material ids (N,), masses (N,) [kg] of the spheres."""
    ids = sphere_ids() if ids is None else ids
    bodies = [O.bodies[int(i)] for i in ids]
    pos = np.array([tuple(b.state.pos) for b in bodies], dtype=float).reshape(-1, 3)
    rad = np.array([b.shape.radius for b in bodies], dtype=float)
    mat = np.array([b.material.id for b in bodies], dtype=np.int64)
    mass = np.array([b.state.mass for b in bodies], dtype=float)
    return pos, rad, mat, mass


def contact_pairs_forces(ids=None):
    """Real sphere-sphere contacts: index pairs into ``ids`` and normal forces [N] (a lighter :func:`contact_arrays`)."""
    ids = sphere_ids() if ids is None else ids
    index = {int(b): k for k, b in enumerate(ids)}
    pairs, fn = [], []
    for i in O.interactions:
        if i.isReal and i.id1 in index and i.id2 in index:
            pairs.append((index[i.id1], index[i.id2]))
            fn.append(tuple(i.phys.normalForce))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array(fn, dtype=float).reshape(-1, 3)


def contact_arrays(ids=None):
    """Real sphere-sphere contacts: index pairs into ``ids``, contact points, normal/shear forces, overlaps."""
    ids = sphere_ids() if ids is None else ids
    index = {int(b): k for k, b in enumerate(ids)}
    pairs, points, fn, fs, overlap = [], [], [], [], []
    for i in O.interactions:
        if not i.isReal or i.id1 not in index or i.id2 not in index:
            continue
        pairs.append((index[i.id1], index[i.id2]))
        points.append(tuple(i.geom.contactPoint))
        fn.append(tuple(i.phys.normalForce))
        fs.append(tuple(i.phys.shearForce))
        overlap.append(i.geom.penetrationDepth)
    return (
        np.array(pairs, dtype=np.int64).reshape(-1, 2),
        np.array(points, dtype=float).reshape(-1, 3),
        np.array(fn, dtype=float).reshape(-1, 3),
        np.array(fs, dtype=float).reshape(-1, 3),
        np.array(overlap, dtype=float),
    )


def write_snapshot(path, material_names, extra=None):
    """Write the spheres and their contacts to ``path`` (NPZ, atomically); returns the arrays written."""
    ids = sphere_ids()
    pos, rad, mat, mass = sphere_arrays(ids)
    pairs, points, fn, fs, overlap = contact_arrays(ids)
    vel = np.array([tuple(O.bodies[int(i)].state.vel) for i in ids], dtype=float).reshape(-1, 3)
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
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **data)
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


class ProgressLog:
    """Line-buffered log with percent done and ETA (written beside the outputs)."""

    def __init__(self, path):
        self.fh = open(path, "a", buffering=1)
        self.t0 = time.time()

    def __call__(self, msg, fraction=None):
        elapsed = time.time() - self.t0
        text = f"[{elapsed:8.1f} s] {msg}"
        if fraction is not None and fraction > 0:
            eta = elapsed * (1.0 - fraction) / fraction
            text += f" | {100 * fraction:5.1f} % | ETA {eta:7.0f} s"
        print(text, flush=True)
        self.fh.write(text + "\n")

    def close(self):
        self.fh.close()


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
        ``porosity_voxel`` (``voxelPorosity`` in the shrunk box of the tablet), ``porosity_cylinder``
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
    eps_vox = float(utils.voxelPorosity(int(resolution), tuple(start), tuple(end))) if np.all(end > start) else float("nan")
    r_tab = float(np.sort(np.hypot(p[:, 0], p[:, 1]) + r)[::-1][k])
    h_tab = float(hi[2] - lo[2])
    eps_cyl = cylinder_porosity(float(np.sum(4.0 / 3.0 * np.pi * r**3)), r_tab, h_tab)
    return {"porosity_voxel": eps_vox, "porosity_cylinder": eps_cyl, "tablet_radius_m": r_tab, "tablet_height_m": h_tab, "detached_spheres": int((~keep).sum())}


def check_threads(requested, log):
    """Log a warning when the run asked for another thread count than the one YADE started with."""
    if O.numThreads != requested:
        log(
            f"WARNING: threads = {requested} requested but YADE runs {O.numThreads} thread(s); YADE fixes it at "
            "start-up: yade -j N, yade-batch --job-threads N or a !OMP_NUM_THREADS column"
        )

