"""A DEM engine in pure numpy for tests of the disintegration loop without YADE.

:class:`FakeEngine` implements :class:`disintegration.engine.Engine` on a small packing.  Its
"DEM" is a caricature that is enough to exercise the loop: after a radius change the packing
expands affinely about its bottom centre by the ratio of the mean radius to the mean dry radius
(so the front face rises as wetted particles swell and stops rising when they are done), and the
unbalanced force decays as ``exp(-steps / relax_scale)``.  Contacts are the overlapping pairs;
their normal force is ``k_n`` times the overlap.  It can save and load its state (the checkpoint's
``state.yade.gz`` holds an NPZ) and can be told to fail: raise at a given ``run`` call (a killed
process) or put NaN into the positions (an invalid simulation).

:func:`fcc_packing` makes a small cylindrical tablet and :func:`write_compaction_folder` the
compaction run folder the disintegration's validation reads.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from disintegration.bonds import BondContacts
from runfolder.files import write_json, write_npz


class Interrupted(RuntimeError):
    """Raised by :meth:`FakeEngine.run` at ``interrupt_at_run`` (stands for a killed process)."""


class FakeEngine:
    """See the module docstring.

    Parameters
    ----------
    positions : (N, 3) array [m]
    radii : (N,) array [m]
    labels : list of str
        Material label of each sphere.
    density : float
        Sphere density [kg/m^3] (masses and inertia of solid spheres).
    kp_max : float
        Plastic stiffness [N/m] the loop's stable step uses.
    k_n : float
        Contact stiffness [N/m] of the reported normal forces.
    relax_scale : float
        Steps over which the unbalanced force falls by e.
    interrupt_at_run : int, optional
        Raise :class:`Interrupted` at this call of :meth:`run` (1-based).
    nan_at_run : int, optional
        From this call of :meth:`run` on, the positions are NaN.
    kc0 : float
        Adhesion stiffness [N/m] of a contact when it is made (the wet-bond calls report and set it; the
        caricature DEM does not use it; 0.1 k_n, the ratio kc / k1 of Table 5.5).
    """

    version = "fake-engine 1"

    def __init__(
        self,
        positions,
        radii,
        labels,
        density=1500.0,
        kp_max=1e4,
        k_n=1e3,
        relax_scale=150.0,
        interrupt_at_run=None,
        nan_at_run=None,
        kc0=100.0,
    ):
        self.pos = np.asarray(positions, float).copy()
        self.rad = np.asarray(radii, float).copy()
        self.labels = list(labels)
        self.mass = 4.0 / 3.0 * np.pi * self.rad**3 * density
        self.inert = np.repeat((0.4 * self.mass * self.rad**2)[:, None], 3, axis=1)
        self.vel = np.zeros_like(self.pos)
        self.frozen = np.zeros(self.rad.size, bool)
        self.kp_max, self.k_n, self.relax_scale = float(kp_max), float(k_n), float(relax_scale)
        self.dt, self.threads = 1e-7, 1
        self.ub = 0.0
        self.runs = 0
        self.steps = 0
        self.interrupt_at_run, self.nan_at_run = interrupt_at_run, nan_at_run
        self.kc0 = float(kc0)
        self.adhesion = {}  # pair key -> kc [N/m] of the contacts, as the wet-bond model sets them
        self.sticky = True  # new contacts get kc0 (False after no_new_adhesion)
        self._bond_keys = np.zeros(0, np.int64)
        self._ref = None  # (dry positions, mean dry radius, bottom centre) of the affine expansion
        self.holder = None  # (z, sense) of a sample holder: the expanded tablet is shifted to stay on its side
        self._set_reference()

    def _set_reference(self):
        lo = self.pos.min(axis=0)
        centre = np.array([self.pos[:, 0].mean(), self.pos[:, 1].mean(), lo[2]])
        self._ref = (self.pos.copy(), float(self.rad.mean()), centre)

    # --------------------------------------------------------------------- state
    def save_state(self, path):
        p0, r0, c = self._ref
        write_npz(
            path,
            dict(
                pos=self.pos,
                rad=self.rad,
                mass=self.mass,
                inert=self.inert,
                frozen=self.frozen,
                labels=np.array(self.labels),
                ref_pos=p0,
                ref_r=np.array(r0),
                ref_c=c,
                dt=np.array(self.dt),
                ub=np.array(self.ub),
                holder=np.array(self.holder if self.holder else (np.nan, 0.0)),
                adhesion_keys=np.array(sorted(self.adhesion), dtype=np.int64),
                adhesion=np.array([self.adhesion[k] for k in sorted(self.adhesion)], dtype=float),
                sticky=np.array(self.sticky),
                steps=np.array(self.steps),
            ),
            compressed=False,
        )

    @classmethod
    def load(cls, path, **kwargs):
        with open(path, "rb") as fh:
            d = dict(np.load(fh, allow_pickle=False))
        eng = cls(d["pos"], d["rad"], [str(s) for s in d["labels"]], **kwargs)
        eng.mass, eng.inert, eng.frozen = d["mass"], d["inert"], d["frozen"].astype(bool)
        eng._ref = (d["ref_pos"], float(d["ref_r"]), d["ref_c"])
        eng.dt, eng.ub = float(d["dt"]), float(d["ub"])
        if "adhesion_keys" in d:
            eng.adhesion = {int(k): float(v) for k, v in zip(d["adhesion_keys"], d["adhesion"])}
            eng.sticky, eng.steps = bool(d["sticky"]), int(d["steps"])
        if "holder" in d and np.isfinite(d["holder"][0]):
            eng.holder = (float(d["holder"][0]), int(d["holder"][1]))
        return eng

    # --------------------------------------------------------------------- reads
    def material_labels(self):
        return list(self.labels)

    def positions(self):
        return self.pos.copy()

    def radii(self):
        return self.rad.copy()

    def masses(self):
        return self.mass.copy()

    def inertia(self):
        return self.inert.copy()

    def velocities(self):
        return self.vel.copy()

    def _pairs(self):
        if not np.all(np.isfinite(self.pos)):
            return np.zeros((0, 2), np.int64), np.zeros(0)
        cand = cKDTree(self.pos).query_pairs(2.0 * float(self.rad.max()), output_type="ndarray")
        if len(cand) == 0:
            return np.zeros((0, 2), np.int64), np.zeros(0)
        d = np.linalg.norm(self.pos[cand[:, 0]] - self.pos[cand[:, 1]], axis=1)
        overlap = self.rad[cand[:, 0]] + self.rad[cand[:, 1]] - d
        keep = overlap > 0
        return cand[keep].astype(np.int64), overlap[keep]

    def contacts(self, with_points=False):
        pairs, overlap = self._pairs()
        a, b = self.pos[pairs[:, 0]], self.pos[pairs[:, 1]]
        n = (b - a) / np.maximum(np.linalg.norm(b - a, axis=1), 1e-300)[:, None]
        fn = -self.k_n * overlap[:, None] * n
        points = None
        if with_points:
            ra = self.rad[pairs[:, 0]]
            points = a + n * (ra - 0.5 * overlap)[:, None]
        return pairs, fn, points

    def contact_stiffness(self):
        pairs, _ = self._pairs()
        return pairs, np.full(len(pairs), float(self.k_n)), np.zeros(len(pairs))

    def displace(self, u):
        self.displaced = getattr(self, "displaced", 0) + 1
        self.pos[~self.frozen] += np.asarray(u, float)[~self.frozen]
        self.vel[:] = 0.0

    def body_forces(self):
        pairs, fn, _ = self.contacts()
        f = np.zeros_like(self.pos)
        np.add.at(f, pairs[:, 0], fn)
        np.add.at(f, pairs[:, 1], -fn)
        return self.ub * f

    def mean_force(self):
        _, fn, _ = self.contacts()
        return self.ub * (float(np.linalg.norm(fn, axis=1).mean()) if len(fn) else 0.0)

    def unbalanced_force(self):
        return self.ub

    def voxel_porosity(self, resolution, lo, hi):
        """Share of the centres of a grid (at most 30 per axis) in the box that no sphere covers."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        n = min(int(resolution), 30)
        axes = [lo[i] + (np.arange(n) + 0.5) * (hi[i] - lo[i]) / n for i in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        d, k = cKDTree(self.pos).query(pts, k=min(4, self.rad.size))
        covered = np.any(d <= self.rad[k], axis=1)
        return float(1.0 - covered.mean())

    # --------------------------------------------------------------------- writes
    def run(self, steps):
        self.runs += 1
        if self.interrupt_at_run is not None and self.runs >= self.interrupt_at_run:
            raise Interrupted(f"fake engine interrupted at run call {self.runs}")
        self.steps += int(steps)
        p0, r0, c = self._ref
        scale = float(self.rad.mean()) / r0
        moving = ~self.frozen
        self.pos[moving] = c + (p0[moving] - c) * scale
        if self.holder is not None:  # a rigid push off the plane, the whole tablet at once
            z, sense = self.holder
            if sense > 0:
                self.pos[moving, 2] += max(0.0, z - float((self.pos[moving, 2] - self.rad[moving]).min()))
            else:
                self.pos[moving, 2] -= max(0.0, float((self.pos[moving, 2] + self.rad[moving]).max()) - z)
        self.ub *= float(np.exp(-int(steps) / self.relax_scale))
        if self.nan_at_run is not None and self.runs >= self.nan_at_run:
            self.pos[:] = np.nan

    def set_mass(self, mass, inertia):
        self.mass = np.asarray(mass, float).copy()
        self.inert = np.asarray(inertia, float).copy()

    def resize(self, idx, radius, mass_factor=None, inertia_factor=None, inertia=None):
        idx = np.asarray(idx, np.int64)
        self.rad[idx] = radius
        if mass_factor is not None:
            self.mass[idx] *= mass_factor
        if inertia_factor is not None:
            self.inert[idx] *= np.asarray(inertia_factor)[:, None]
        if inertia is not None:
            self.inert[idx] = inertia
        if idx.size:
            self.ub = 1.0

    def redetect(self, far_point):
        pass

    def stop(self):
        self.vel[:] = 0.0

    def freeze(self, k):
        if self.frozen[k]:
            return False
        self.frozen[k] = True
        return True

    def add_holder(self, z, sense):
        self.holder = (float(z), int(sense))

    # --------------------------------------------------------------------- wet bonds, fragments
    def bonds(self):
        pairs, overlap = self._pairs()
        keys = np.minimum(pairs[:, 0], pairs[:, 1]) * self.rad.size + np.maximum(pairs[:, 0], pairs[:, 1])
        live = set(int(k) for k in keys)
        for k in [k for k in self.adhesion if k not in live]:  # separated: the contact is gone (YADE erases it)
            del self.adhesion[k]
        for k in keys:  # a new contact (or one touching again) gets what the materials give
            self.adhesion.setdefault(int(k), self.kc0 if self.sticky else 0.0)
        self._bond_keys = keys
        kc = np.array([self.adhesion[int(k)] for k in keys], dtype=float)
        # the caricature's springs are linear (k_n); a bond's strength takes half the overlap as its plastic one,
        # so every contact is pressed beyond it
        k2 = np.full(len(keys), self.k_n)
        return BondContacts(pairs, kc, k2, 0.5 * overlap, overlap, self.k_n * overlap)

    def set_adhesion(self, kc):
        if len(kc) != len(self._bond_keys):
            raise ValueError(f"{len(kc)} adhesion values for the {len(self._bond_keys)} contacts of the last bonds()")
        for k, v in zip(self._bond_keys, kc):
            self.adhesion[int(k)] = float(v)

    def no_new_adhesion(self):
        self.sticky = False

    def park(self, idx, positions):
        idx = np.asarray(idx, np.int64)
        self.pos[idx] = positions
        self._ref[0][idx] = positions  # the affine expansion leaves frozen spheres where they are
        self.vel[idx] = 0.0
        self.frozen[idx] = True


def fcc_packing(radius=1e-4, tablet_radius=6e-4, height=5e-4, overlap=0.02, minor_every=0):
    """Spheres of ``radius`` [m] on an FCC lattice in a cylinder, neighbours overlapping by ``overlap`` radii.

    Returns positions (N, 3) [m], radii (N,) [m] and labels (``"PH101"``, every ``minor_every``-th ``"CCS"``).
    """
    a = 2.0 * np.sqrt(2.0) * radius * (1.0 - overlap / 2.0)  # cubic cell: neighbours at a / sqrt(2)
    n = int(np.ceil(2 * tablet_radius / a)) + 1
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.array(
        [(i, j, k) for i in range(-n, n + 1) for j in range(-n, n + 1) for k in range(0, int(height / a) + 1)], float
    )
    pts = (g[:, None, :] + base[None]).reshape(-1, 3) * a
    keep = (np.hypot(pts[:, 0], pts[:, 1]) + radius <= tablet_radius) & (pts[:, 2] <= height - 2 * radius)
    pos = pts[keep] + np.array([0.0, 0.0, radius])
    rad = np.full(len(pos), float(radius))
    labels = ["CCS" if minor_every and k % minor_every == 0 else "PH101" for k in range(len(pos))]
    return pos, rad, labels


def write_compaction_folder(path, positions, radii, labels, formulation="PH101_CCS5", porosity=0.15):
    """A compaction run folder as the disintegration's validation reads it: ``manifest.json`` and a state file
    (``state.yade.gz``, the fake engine's NPZ)."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    names = sorted(set(labels), key=list(labels).index)
    FakeEngine(positions, radii, labels).save_state(path / "state.yade.gz")
    h = float((np.asarray(positions)[:, 2] + radii).max() - (np.asarray(positions)[:, 2] - radii).min())
    write_json(
        path / "manifest.json",
        {
            "kind": "compaction",
            "parameters": {"formulation": formulation, "voxel_box_shrink_d50": 0.5, "dem_params": "thesis"},
            "results": {"porosity_voxel_final": porosity, "tablet_height_m": h},
            "material_names": names,
            "seeds": {"fill": 0},
        },
    )
    return path


def fake_compact(path):
    """The loop tests' compaction folder: a small FCC tablet (40 um spheres, every 7th a CCS one) at ``path``."""
    return write_compaction_folder(path, *fcc_packing(radius=40e-6, tablet_radius=250e-6, height=260e-6, minor_every=7))
