"""Synthetic run folders that follow docs/run_format.md exactly, with known answers (tests, benchmarks, DoE).

:func:`write_disintegration_run` writes a complete fake disintegration run
(``timeseries.csv`` with every contract column, ``snapshots/index.csv`` and
``snap_NNNN.npz`` with particles and triangulation cells, ``log.txt``,
``manifest.json`` last) next to a compaction run (:func:`write_compaction_run`:
``compaction.csv``, ``snapshot.npz``, ``manifest.json``).  Nothing runs YADE.

The fake tablet is a jittered, slightly overlapping FCC packing in a cylinder.
Its evolution is prescribed so the analysis has exact answers
(:class:`SyntheticRun` holds them):

* front ``L(t) = a t^b`` (a power law, Table 5.6 style), reaching the bottom at ``t_end``;
* the tablet dilates uniformly in z from its bottom, ``z -> z (1 + s(t)/H0)``, with the
  front-face swelling ``s(t) = s_max (t/t_peak) exp(1 - t/t_peak)`` (maximum exactly at
  ``t_peak``, a row time); particles and cell centres move alike;
* cells: either a regular grid with known initial radii (``cells="grid"``: radii uniform
  in [r_lo, r_hi], a few above 100 um that the thesis's filter must drop), whose radius at
  time ``t`` is ``r0 * ratio_behind(t)`` behind the front and ``r0 * ratio_ahead`` ahead of it,
  with ``ratio_behind(t) = 1 - ratio_drop * t / t_end``; or the Delaunay tetrahedra of the
  particle centres (``cells="delaunay"``: centroid, approximate inscribed radius, volume and
  sphere-volume porosity, as YADE's PFV reports them) for realistic cell counts;
* released fraction: a linear ramp from 0 at ``t_rel_start`` to ``rel_max`` at ``t_rel_end``
  (rows on the grid, so the 50 % time is exact under linear interpolation); the contact graph
  is that of t = 0 (particles without contact at t = 0 are dropped), and in each snapshot the
  highest ``round(f N)`` particles lose all their contacts (``known["released_fraction_snapshots"]``:
  the share of particles left without contact, those plus any whose contacts were all with them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import Delaunay, cKDTree

from liquid.cells import solid_angles
from measures.curves import MAX_REL_TOL
from runfolder.files import write_csv, write_text
from runfolder.manifest import manifest, publish_manifest

# --------------------------------------------------------------------------- packings


def fcc_cylinder(radius, height, r_mean, overlap=0.08, r_sd=0.08, jitter=0.03, seed=0):
    """Jittered FCC packing of spheres with centres inside a cylinder (axis z, bottom at z = 0).

    Parameters
    ----------
    radius, height : float
        Cylinder radius and height [m]; sphere centres keep ``r_i`` from the side and the faces.
    r_mean : float
        Mean sphere radius [m].
    overlap : float
        Nearest-neighbour distance is ``2 r_mean (1 - overlap)``.
    r_sd : float
        Relative standard deviation of the (normal, clipped at +-3 sd) radii.
    jitter : float
        Uniform random displacement of each centre, as a fraction of ``r_mean``.
    seed : int

    Returns
    -------
    positions : (N, 3) ndarray [m]
    radii : (N,) ndarray [m]
    """
    rng = np.random.default_rng(seed)
    d_nn = 2.0 * r_mean * (1.0 - overlap)
    a = d_nn * np.sqrt(2.0)  # cubic cell edge
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) * a
    n_xy = int(np.ceil(radius / a)) + 1
    n_z = int(np.ceil(height / a)) + 1
    i, j, k = np.meshgrid(np.arange(-n_xy, n_xy + 1), np.arange(-n_xy, n_xy + 1), np.arange(0, n_z + 1), indexing="ij")
    cells = np.column_stack([i.ravel(), j.ravel(), k.ravel()]) * a
    pts = (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3)
    pts = pts + rng.uniform(-jitter * r_mean, jitter * r_mean, pts.shape)
    pts[:, 2] += r_mean
    r = r_mean * (1.0 + r_sd * np.clip(rng.standard_normal(len(pts)), -3, 3))
    inside = (np.hypot(pts[:, 0], pts[:, 1]) <= radius - r) & (pts[:, 2] >= r) & (pts[:, 2] <= height - r)
    return pts[inside], r[inside]


def contacts(positions, radii):
    """Index pairs (C, 2) of overlapping spheres."""
    p = np.asarray(positions, float)
    r = np.asarray(radii, float)
    pairs = cKDTree(p).query_pairs(2.0 * r.max(), output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    d = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
    return pairs[d < r[pairs[:, 0]] + r[pairs[:, 1]]].astype(np.int64)


def delaunay_cells(positions, radii):
    """Tetrahedral pore cells of a packing, approximating YADE's PFV cell data.

    Returns
    -------
    dict
        ``cell_centre_m`` (centroids), ``cell_radius_m`` (largest sphere at the centroid that clears the
        four spheres, >= 0), ``cell_volume_m3``, ``cell_porosity`` (``1 - sum(Omega_i r_i^3 / 3) / V``, the
        solid angle ``Omega_i`` at each vertex by Van Oosterom and Strackee's formula; overlaps counted twice
        as in YADE).
    """
    p = np.asarray(positions, float)
    r = np.asarray(radii, float)
    tet = Delaunay(p).simplices
    v = p[tet]  # (M, 4, 3)
    centre = v.mean(axis=1)
    clearance = np.linalg.norm(v - centre[:, None, :], axis=2) - r[tet]
    e1, e2, e3 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]
    vol = np.abs(np.einsum("md,md->m", e1, np.cross(e2, e3))) / 6.0
    omega = solid_angles(v)
    solid = np.sum(omega * r[tet] ** 3 / 3.0, axis=1)
    keep = vol > 0
    return {
        "cell_centre_m": centre[keep],
        "cell_radius_m": np.maximum(clearance.min(axis=1), 0.0)[keep],
        "cell_volume_m3": vol[keep],
        "cell_porosity": (1.0 - solid / np.where(vol > 0, vol, 1.0))[keep],
    }


def grid_cells(radius, height, spacing, r_lo, r_hi, big_fraction=0.02, seed=1):
    """Cells on a regular grid inside a cylinder with known initial radii.

    Radii are uniform in ``[r_lo, r_hi]``; a ``big_fraction`` of the cells get 110-150 um (to be filtered).
    Porosities are uniform in [-0.1, 0.6] (some outside the thesis's [0, 0.5]); volumes ``spacing^3``.
    """
    rng = np.random.default_rng(seed)
    g = np.arange(-radius + spacing / 2, radius, spacing)
    gz = np.arange(spacing / 2, height, spacing)
    x, y, z = np.meshgrid(g, g, gz, indexing="ij")
    c = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    c = c[np.hypot(c[:, 0], c[:, 1]) <= radius - spacing / 2]
    r = rng.uniform(r_lo, r_hi, len(c))
    big = rng.random(len(c)) < big_fraction
    r[big] = rng.uniform(110e-6, 150e-6, big.sum())
    return {
        "cell_centre_m": c,
        "cell_radius_m": r,
        "cell_volume_m3": np.full(len(c), spacing**3),
        "cell_porosity": rng.uniform(-0.1, 0.6, len(c)),
    }


# --------------------------------------------------------------------------- run folders


@dataclass
class SyntheticSpec:
    """Parameters of a synthetic run (SI units)."""

    tablet_radius: float = 0.25e-3
    height: float = 0.4e-3
    r_mean: float = 40e-6
    overlap: float = 0.08
    seed: int = 0
    formulation: str = "PH101_CCS5"
    material_names: tuple = ("PH101", "CCS")
    minor_fraction: float = 0.1  # share of particles of the second material
    diffusivity: float = 3.9639e-10  # PH101 (Table 4.2) [m^2/s]
    eps0: float = 0.15
    power_law: tuple = (0.1359e-3, 0.8279)  # PH101_CCS5, Table 5.6 [m s^-b], [-]
    n_rows: int = 41
    snapshot_every: int = 5
    peak_row: int = 20
    s_max: float = 40e-6
    rel_start_row: int = 10
    rel_end_row: int = 40
    rel_max: float = 0.8
    cells: str = "grid"  # "grid", "delaunay" or "none"
    cell_spacing: float = 25e-6
    cell_r_lo: float = 5e-6
    cell_r_hi: float = 60e-6
    ratio_drop: float = 0.25
    ratio_ahead: float = 1.0
    particle_growth: float = 0.05  # relative radius increase of wetted particles
    force_scale: float = 0.5  # [N]


@dataclass
class SyntheticRun:
    """Paths of a synthetic run and the answers the analysis must find."""

    path: Path
    compaction_path: Path
    spec: SyntheticSpec
    times: np.ndarray
    snapshot_times: np.ndarray
    t_end: float
    t_max_s: float
    t_star_max: float
    t50_released_s: float
    h0: float
    z_front: np.ndarray  # per snapshot [m]
    n_particles: int
    known: dict = field(default_factory=dict)

    def ratio_behind(self, t):
        """Prescribed PS/PS0 of the cells behind the front at time ``t`` [-]."""
        return 1.0 - self.spec.ratio_drop * np.asarray(t, float) / self.t_end


def _swelling(t, s_max, t_peak):
    x = np.asarray(t, float) / t_peak
    return s_max * x * np.exp(1.0 - x)


def write_compaction_run(path, positions, radii, material_index, material_names, formulation="PH101_CCS5", eps=0.15):
    """A compaction run folder (``compaction.csv``, ``snapshot.npz``, ``manifest.json``) for a given packing."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    p = np.asarray(positions, float)
    r = np.asarray(radii, float)
    n = len(r)
    pairs = contacts(p, r)
    rng = np.random.default_rng(3)
    np.savez(
        path / "snapshot.npz",
        body_id=np.arange(n),
        position_m=p,
        radius_m=r,
        material_id=np.asarray(material_index),
        material_index_of_body=np.asarray(material_index),
        material_names=np.asarray(material_names),
        mass_kg=1561.0 * 4.0 / 3.0 * np.pi * r**3,
        velocity_m_s=np.zeros((n, 3)),
        contact_pair=pairs,
        contact_point_m=0.5 * (p[pairs[:, 0]] + p[pairs[:, 1]]),
        contact_normal_force_N=rng.normal(0, 0.1, (len(pairs), 3)),
        contact_shear_force_N=rng.normal(0, 0.01, (len(pairs), 3)),
        contact_overlap_m=np.maximum(
            r[pairs[:, 0]] + r[pairs[:, 1]] - np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1), 0
        ),
        time_s=np.float64(0.05),
        iteration=np.int64(5000),
    )
    # loading to 170 MPa (sum convention), unloading, ejection, relaxation
    phases = ["approach"] * 5 + ["load"] * 20 + ["unload"] * 10 + ["eject"] * 2 + ["relax"] * 3
    m = len(phases)
    t = np.linspace(0.0, 0.05, m)
    area = np.pi * 1e-6
    load = np.concatenate([np.zeros(5), np.linspace(0, 1, 20) ** 2, np.linspace(1, 0, 10) ** 2, np.zeros(5)])
    p_sum = 170e6 * load
    por = np.concatenate(
        [
            np.linspace(0.70, 0.50, 5),
            0.50 - (0.50 - eps + 0.03) * np.sqrt(np.linspace(0, 1, 20)),
            np.linspace(eps - 0.03, eps, 10),
            np.full(5, eps),
        ]
    )
    df = pd.DataFrame(
        {
            "time_s": t,
            "iteration": np.arange(m) * 125,
            "phase": phases,
            "z_upper_m": 3e-3 - np.linspace(0, 2.1e-3, m),
            "z_lower_m": np.zeros(m),
            "force_upper_N": p_sum * area / 2,
            "force_lower_N": p_sum * area / 2,
            "pressure_upper_Pa": p_sum / 2,
            "pressure_lower_Pa": p_sum / 2,
            "pressure_reported_Pa": p_sum,
            "porosity_cylinder": por - 0.02,
            "porosity_voxel": por,
            "inertial_number": np.full(m, 1e-3),
            "unbalanced_force": np.full(m, 0.05),
        }
    )
    write_csv(path / "compaction.csv", df)
    h = float((p[:, 2] + r).max() - (p[:, 2] - r).min())
    results = {
        "porosity_voxel_final": eps,
        "porosity_cylinder_final": eps - 0.02,
        "porosity_voxel_in_die": eps - 0.03,
        "tablet_height_m": h,
        "tablet_radius_m": float((np.hypot(p[:, 0], p[:, 1]) + r).max()),
        "particles": {name: int(np.sum(np.asarray(material_index) == i)) for i, name in enumerate(material_names)},
    }
    publish_manifest(  # as compact.py does: last, with the checksums of the outputs
        path,
        manifest(
            "compaction",
            {"formulation": formulation, "synthetic": True},
            dem_steps=5000,
            wall_s=1.0,
            extra={"results": results},
        ),
    )
    return path


def write_disintegration_run(
    path, spec: SyntheticSpec | None = None, compaction_path=None, **overrides
) -> SyntheticRun:
    """Write a synthetic disintegration run folder (and its compaction run) following docs/run_format.md.

    Parameters
    ----------
    path : path-like
        Run folder to create.
    spec : SyntheticSpec, optional
        Parameters; ``overrides`` replace single fields.
    compaction_path : path-like, optional
        Where to write the compaction run (default ``<path>_compaction`` beside the run).

    Returns
    -------
    SyntheticRun
    """
    spec = dataclasses.replace(spec or SyntheticSpec(), **overrides)
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    comp_path = Path(compaction_path) if compaction_path else path.parent / f"{path.name}_compaction"
    rng = np.random.default_rng(spec.seed)

    pos0, rad0 = fcc_cylinder(spec.tablet_radius, spec.height, spec.r_mean, spec.overlap, seed=spec.seed)
    touching = np.bincount(contacts(pos0, rad0).ravel(), minlength=len(rad0)) > 0
    pos0, rad0 = pos0[touching], rad0[touching]  # no loose particle at t = 0
    pairs0 = contacts(pos0, rad0)  # the contact graph is prescribed: only releases remove contacts
    n = len(rad0)
    mat = (
        (rng.random(n) < spec.minor_fraction).astype(np.int64)
        if len(spec.material_names) > 1
        else np.zeros(n, np.int64)
    )
    write_compaction_run(comp_path, pos0, rad0, mat, spec.material_names, spec.formulation, spec.eps0)
    z_bottom = float((pos0[:, 2] - rad0).min())
    h0 = float((pos0[:, 2] + rad0).max() - z_bottom)

    a, b = spec.power_law
    t_end = (h0 / a) ** (1.0 / b)  # front reaches the bottom
    times = np.linspace(0.0, t_end, spec.n_rows)
    t_peak = times[spec.peak_row]
    swell = _swelling(times, spec.s_max, t_peak)
    depth = a * times**b
    t_a, t_b = times[spec.rel_start_row], times[spec.rel_end_row]
    released = spec.rel_max * np.clip((times - t_a) / (t_b - t_a), 0.0, 1.0)
    t50 = t_a + 0.5 / spec.rel_max * (t_b - t_a) if spec.rel_max >= 0.5 else float("nan")

    if spec.cells == "grid":
        cells0 = grid_cells(
            spec.tablet_radius, h0, spec.cell_spacing, spec.cell_r_lo, spec.cell_r_hi, seed=spec.seed + 1
        )
        cells0["cell_centre_m"][:, 2] += z_bottom
    elif spec.cells == "delaunay":
        cells0 = delaunay_cells(pos0, rad0)
    else:
        cells0 = None

    snap_dir = path / "snapshots"
    snap_dir.mkdir(exist_ok=True)
    snap_rows, z_fronts, index_rows, isolated = [], [], [], []
    top_window = 3.0 * 2 * spec.r_mean
    central = np.hypot(pos0[:, 0], pos0[:, 1]) <= top_window
    for row in range(0, spec.n_rows, spec.snapshot_every):
        t = times[row]
        strain = swell[row] / h0
        pos = pos0.copy()
        pos[:, 2] = z_bottom + (pos0[:, 2] - z_bottom) * (1.0 + strain)
        z_top = float(pos[central, 2].max() + rad0.mean())
        z_front = z_top - depth[row]
        wet = pos[:, 2] >= z_front
        rad = rad0 * np.where(wet, 1.0 + spec.particle_growth * t / t_end, 1.0)
        n_rel = int(round(released[row] * n))
        order = np.argsort(-pos[:, 2], kind="stable")
        rel = np.zeros(n, bool)
        rel[order[:n_rel]] = True
        pairs = pairs0[~(rel[pairs0[:, 0]] | rel[pairs0[:, 1]])]
        # a particle whose every contact was with released ones is released too (it has no contact left)
        isolated.append(float(np.mean(np.bincount(pairs.ravel(), minlength=n) == 0)))
        snap = {
            "time_s": np.float64(t),
            "front_depth_m": np.float64(depth[row]),
            "z_top_m": np.float64(z_top),
            "position_m": pos,
            "radius_m": rad,
            "radius0_m": rad0,
            "material_index": mat,
            "material_names": np.asarray(spec.material_names),
            "force_N": rng.normal(0.0, spec.force_scale * (0.2 + swell[row] / spec.s_max), (n, 3)),
            "swell_start_s": np.where(wet, (np.clip(z_top - pos[:, 2], 0, None) / a) ** (1.0 / b), np.nan),
            "f_w": np.where(wet, 0.6, 0.0),
            "in_largest_fragment": ~rel,
            "contact_pair": pairs,
        }
        if cells0 is not None:
            c = cells0["cell_centre_m"].copy()
            c[:, 2] = z_bottom + (c[:, 2] - z_bottom) * (1.0 + strain)
            behind = c[:, 2] >= z_front
            factor = (
                np.where(behind, 1.0 - spec.ratio_drop * t / t_end, spec.ratio_ahead)
                if spec.cells == "grid"
                else np.ones(len(c))
            )
            snap.update(
                cell_centre_m=c,
                cell_radius_m=cells0["cell_radius_m"] * factor,
                cell_porosity=cells0["cell_porosity"],
                cell_volume_m3=cells0["cell_volume_m3"] * (1.0 + strain),
            )
        k = len(index_rows)
        fname = f"snap_{k:04d}.npz"
        np.savez(snap_dir / fname, **snap)
        index_rows.append({"snapshot": k, "time_s": t, "front_depth_m": depth[row], "file": fname})
        snap_rows.append(row)
        z_fronts.append(z_front)
    write_csv(snap_dir / "index.csv", pd.DataFrame(index_rows))

    ts = _timeseries(spec, times, depth, swell, released, z_bottom, h0, n, cells0)
    write_csv(path / "timeseries.csv", ts)
    write_text(path / "log.txt", f"synthetic run: {spec.n_rows} updates, 100 % done\n")
    # the swelling maximum as the project defines it (measures.curves.swelling_maximum): the first sampled
    # time within MAX_REL_TOL of the peak - on this curve x exp(1 - x), x = t / t_peak, before the peak itself
    t_max = float(times[np.flatnonzero(swell >= (1.0 - MAX_REL_TOL) * swell.max())[0]])
    t_star_max = t_max * spec.diffusivity / h0**2
    snap_t = times[snap_rows]
    results = {
        "eps0": spec.eps0,
        "h0_m": h0,
        "t_max_s": t_max,
        "t_star_max": t_star_max,
        "swelling_max_m": float(swell.max()),
        "released_fraction_final": float(released[-1]),
        "time_to_50pct_released_s": t50 if np.isfinite(t50) else None,
        "stop_reason": "front reached the bottom",
        "updates": len(ts) - 1,  # the driver's count: one row per update after the t = 0 row
    }
    params_ = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(spec).items()}
    params_["synthetic"] = True
    publish_manifest(  # as the driver does: last, with the checksums of the outputs
        path,
        manifest(
            "disintegration",
            params_,
            seeds={"packing": spec.seed},
            dem_steps=int(ts["dem_steps"].sum()),
            wall_s=float(ts["wall_s"].iloc[-1]),
            extra={"compaction": {"path": str(comp_path), "formulation": spec.formulation}, "results": results},
        ),
    )
    known = {"released_fraction_snapshots": np.array(isolated)}
    if spec.cells == "grid":
        later = snap_t > 0
        known["min_ps_ratio"] = float(np.min(1.0 - spec.ratio_drop * snap_t[later] / t_end))
    return SyntheticRun(
        path=path,
        compaction_path=comp_path,
        spec=spec,
        times=times,
        snapshot_times=snap_t,
        t_end=float(t_end),
        t_max_s=t_max,
        t_star_max=t_star_max,
        t50_released_s=float(t50),
        h0=h0,
        z_front=np.array(z_fronts),
        n_particles=n,
        known=known,
    )


def _timeseries(spec, times, depth, swell, released, z_bottom, h0, n, cells0) -> pd.DataFrame:
    """Every column of the contract's ``timeseries.csv``, smooth prescribed curves."""
    import liquid
    import params

    water = params.load_liquid().water.values
    frac = times / times[-1]
    r_c = 20e-6 * (1.0 - 0.1 * frac)
    pc = liquid.capillary_pressure(r_c, water["surface_tension"], water["contact_angle"])
    shallow = depth <= 2.5e-4
    eps_w = np.where(shallow, spec.eps0, spec.eps0 + 0.05 * frac)
    k = liquid.carman_kozeny(spec.r_mean, eps_w, 0.01)
    running_max = np.maximum.accumulate(swell)
    norm = np.divide(swell, running_max, out=np.zeros_like(swell), where=running_max > 0)
    cols = {
        "update": np.arange(len(times)),
        "time_s": times,
        "front_depth_m": depth,
        "z_front_m": z_bottom + h0 + swell - depth,
        "r_c_m": r_c,
        "capillary_pressure_Pa": pc,
        "permeability_m2": k,
        "eps_wetted": eps_w,
        "eps_wetted_cells": np.where(shallow, np.nan, eps_w - 0.02),
        "porosity_voxel_tablet": spec.eps0 + 0.03 * frac**2,
        "porosity_voxel_wetted": np.where(shallow, np.nan, spec.eps0 - 0.01 + 0.06 * frac**2),
        "n_cells": np.full(len(times), 0 if cells0 is None else len(cells0["cell_radius_m"])),
        "mean_pore_radius_m": 25e-6 * (1.0 + 0.1 * frac),
        "tablet_height_m": h0 + swell,
        "tablet_radius_m": np.full(len(times), spec.tablet_radius),
        "front_probe_z_m": z_bottom + h0 + swell - spec.r_mean,
        "back_probe_z_m": np.full(len(times), z_bottom + spec.r_mean),
        "swelling_m": swell,
        "swelling_normalised": norm,
        "t_star": times * spec.diffusivity / h0**2,
        "wetted_fraction": np.clip(depth / h0, 0, 1),
        "released_fraction": released,
    }
    for i, name in enumerate(spec.material_names):
        cols[f"released_fraction_{name}"] = released * (1.2 if i else 0.98)
    cols.update(
        {
            "largest_fragment_fraction": 1.0 - released,
            "fragments": 1 + np.rint(released * n).astype(int),
            "force_mean_N": spec.force_scale * (0.2 + swell / spec.s_max),
            "force_max_N": 4 * spec.force_scale * (0.2 + swell / spec.s_max),
            "dem_steps": np.full(len(times), 1000),
            "relax_steps": np.full(len(times), 200),
            "unbalanced_force": np.full(len(times), 0.01),
            "wall_s": np.linspace(0.0, 60.0, len(times)),
        }
    )
    return pd.DataFrame(cols)
