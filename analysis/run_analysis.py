"""The pore-structure analysis of one disintegration run folder (sections 5.2.3, 5.3.3, 6.3).

Ties the readers (:mod:`runfolder.runs`) to the pure analyses
(:mod:`analysis.pore_sizes`, :mod:`measures.voxels`, :mod:`measures.fragments`)
and writes the tables to ``<run>/analysis/``:

* ``key_times.csv``: the snapshots nearest t = 0, half the time to maximum swelling and the maximum (Fig. 5.9-5.11);
* ``psd.csv``: pore-size distributions at those times, by number and by pore volume (Fig. 5.9);
* ``ps_ratio_depth.csv``: per snapshot, PS/PS0 of the pores up to 0.2 mm behind the front, mean pore
  size of the wetted cells and of those ahead (Fig. 5.12a/b);
* ``ps_ratio_height_pores.csv`` / ``ps_ratio_height.csv``: PS/PS0 of the matched pores < 30 um against
  height, per pore and in slabs, at the chosen times, with the front height (Fig. 5.13);
* ``porosity_map_<axis>_<label>.csv``: cumulative porosity maps of the central cuboid (Fig. 5.10-5.11),
  rows along the first remaining axis, first column its coordinate, header the second axis's coordinates [m];
* ``porosity_profile.csv`` (porosity along z of the cuboid, every snapshot) and ``cuboid_porosity.csv``
  (cuboid porosity and that of its wetted part over time, Fig. 5.8);
* ``fragments.csv``: fragment sizes of the contact graph per snapshot (released fraction, break-up).

Nothing here imports YADE; PoreSpy is imported only when voxels are computed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from liquid.pores import PoreSampling
from measures import fragments
from measures.curves import MAX_REL_TOL, swelling_maximum
from runfolder import runs
from runfolder.files import write_csv

from . import pore_sizes

KEY_LABELS = ("t0", "half", "max")


@dataclass(frozen=True)
class AnalysisOptions:
    """Choices of the run analysis (SI units).

    Parameters
    ----------
    voxel_size : float, optional
        Voxel edge [m]; default :data:`measures.voxels.DEFAULT_VOXEL_SIZE`.
    voxels : bool
        Compute the voxel image, maps and profiles (needs PoreSpy).
    behind_window : float
        Band behind the front for PS/PS0 (0.2 mm, Fig. 5.12b) [m].
    small_pore : float
        Initial size limit of Fig. 5.13 (30 um) [m].
    height_times_s : tuple of float, optional
        Times of Fig. 5.13 [s]; default the half and maximum key times.
    height_bin : float, optional
        Slab thickness for the binned PS/PS0 against height [m]; default 1/20 of the initial thickness.
    match_distance : float, optional
        Pore matching tolerance [m] (default :func:`analysis.pore_sizes.default_match_distance`).
    min_pairs : int
        Fewest matched pores behind the front for a PS/PS0 value (fewer -> NaN: late in a
        break-up the band can hold a handful of cells, whose ratio is noise).
    rules : PoreSampling
        The thesis's cell filters.
    """

    voxel_size: float | None = None
    voxels: bool = True
    behind_window: float = pore_sizes.BEHIND_WINDOW
    small_pore: float = pore_sizes.SMALL_PORE
    height_times_s: tuple | None = None
    height_bin: float | None = None
    match_distance: float | None = None
    min_pairs: int = 10
    rules: PoreSampling = PoreSampling()

    def voxel(self) -> float:
        """Voxel edge in use [m]."""
        from measures.voxels import DEFAULT_VOXEL_SIZE

        return float(self.voxel_size or DEFAULT_VOXEL_SIZE)


@dataclass
class RunAnalysis:
    """Tables of one analysed run (see the module docstring for each)."""

    run: Path
    key_times: pd.DataFrame
    psd: pd.DataFrame
    ps_ratio_depth: pd.DataFrame
    ps_ratio_height_pores: pd.DataFrame
    ps_ratio_height: pd.DataFrame
    fragments: pd.DataFrame
    porosity_profile: pd.DataFrame | None = None
    cuboid_porosity: pd.DataFrame | None = None
    maps: dict = field(default_factory=dict)  # {label: {"x"|"y"|"z": (2-D array, extent_m (4,))}}
    voxel_size: float | None = None
    files: list = field(default_factory=list)


def snapshot_front(snap: dict) -> float:
    """Front height ``z_top - L`` of a snapshot [m]."""
    return float(snap["z_top_m"]) - float(snap["front_depth_m"])


def key_times(ts: pd.DataFrame, index: pd.DataFrame, rel_tol: float = MAX_REL_TOL) -> pd.DataFrame:
    """Snapshots nearest t = 0, ``t_max / 2`` and ``t_max`` (the swelling maximum of ``swelling_m``,
    :func:`measures.curves.swelling_maximum` with the run's ``rel_tol``).

    Returns
    -------
    DataFrame
        ``label`` (``t0``, ``half``, ``max``), ``target_s``, ``snapshot`` (row of ``index``), ``time_s``, ``path``.
    """
    t = ts["time_s"].to_numpy(float)
    t_max = swelling_maximum(t, ts["swelling_m"].to_numpy(float), rel_tol)[0]
    targets = {"t0": float(t[0]) if len(t) else 0.0, "half": 0.5 * t_max, "max": t_max}
    rows = []
    for label, target in targets.items():
        if index.empty or not np.isfinite(target):
            continue
        i = runs.nearest_snapshot(index, target)
        rows.append(
            {
                "label": label,
                "target_s": target,
                "snapshot": i,
                "time_s": float(index["time_s"].iloc[i]),
                "path": index["path"].iloc[i],
            }
        )
    return pd.DataFrame(rows, columns=["label", "target_s", "snapshot", "time_s", "path"])


def psd_table(snapshots: dict, rules: PoreSampling = PoreSampling(), bins=None) -> pd.DataFrame:
    """PSDs by number and by pore volume at each labelled snapshot (Fig. 5.9).

    Parameters
    ----------
    snapshots : dict
        ``{label: (time_s, snapshot dict)}``.

    Returns
    -------
    DataFrame
        Long: ``label, time_s, r_lo_m, r_hi_m, r_mid_m, count, fraction_number, fraction_volume``.
    """
    out = []
    for label, (t, snap) in snapshots.items():
        if not runs.has_cells(snap):
            continue
        r = np.asarray(snap["cell_radius_m"], float)
        keep = pore_sizes.pore_mask(r, rules=rules)
        num = pore_sizes.pore_size_distribution(r, bins=bins, mask=keep)
        vol = pore_sizes.pore_size_distribution(
            r, weights=pore_sizes.void_volume(snap["cell_volume_m3"], snap["cell_porosity"]), bins=bins, mask=keep
        )
        df = num[["r_lo_m", "r_hi_m", "r_mid_m", "count"]].copy()
        df.insert(0, "time_s", t)
        df.insert(0, "label", label)
        df["fraction_number"] = num["fraction"].to_numpy()
        df["fraction_volume"] = vol["fraction"].to_numpy()
        out.append(df)
    cols = ["label", "time_s", "r_lo_m", "r_hi_m", "r_mid_m", "count", "fraction_number", "fraction_volume"]
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame(columns=cols)


def ps_ratio_depth(
    index: pd.DataFrame, options: AnalysisOptions = AnalysisOptions(), first: dict | None = None
) -> pd.DataFrame:
    """PS/PS0 behind the front and mean pore sizes for every snapshot (Fig. 5.12a/b, Fig. 6.10b).

    Each snapshot's cells are matched to the first snapshot's (t = 0) with
    :func:`analysis.pore_sizes.matched_pores`.

    Returns
    -------
    DataFrame
        ``snapshot, time_s, front_depth_m, z_front_m, ps_ratio, n_matched_behind, mean_radius_wetted_m,
        mean_radius_ahead_m`` (``ps_ratio`` NaN at t = 0, without cells, or with fewer than
        ``options.min_pairs`` matched pores in the band).
    """
    cols = [
        "snapshot",
        "time_s",
        "front_depth_m",
        "z_front_m",
        "ps_ratio",
        "n_matched_behind",
        "mean_radius_wetted_m",
        "mean_radius_ahead_m",
    ]
    if index.empty:
        return pd.DataFrame(columns=cols)
    first = first if first is not None else runs.load_snapshot(index["path"].iloc[0])
    rows = []
    for i, row in index.iterrows():
        snap = first if i == 0 else runs.load_snapshot(row["path"])
        zf = snapshot_front(snap)
        rec = {
            "snapshot": int(row["snapshot"]),
            "time_s": float(snap["time_s"]),
            "front_depth_m": float(snap["front_depth_m"]),
            "z_front_m": zf,
        }
        if runs.has_cells(snap) and runs.has_cells(first):
            z = np.asarray(snap["cell_centre_m"], float)[:, 2]
            r = np.asarray(snap["cell_radius_m"], float)
            rec["mean_radius_wetted_m"] = pore_sizes.mean_pore_radius(r, pore_sizes.behind_front(z, zf))
            rec["mean_radius_ahead_m"] = pore_sizes.mean_pore_radius(r, pore_sizes.ahead_of_front(z, zf))
            if i > 0:
                pairs = pore_sizes.matched_pores(first, snap, options.rules, options.match_distance)
                ratio, n = pore_sizes.ratio_behind_front(pairs, zf, options.behind_window)
                rec["ps_ratio"], rec["n_matched_behind"] = (ratio if n >= options.min_pairs else float("nan")), n
            else:
                rec["ps_ratio"], rec["n_matched_behind"] = float("nan"), 0
        rows.append(rec)
    return pd.DataFrame(rows).reindex(columns=cols)


def ps_ratio_height(
    index: pd.DataFrame, times_s, options: AnalysisOptions = AnalysisOptions(), first: dict | None = None, h0=None
):
    """PS/PS0 of the matched pores < 30 um against height at chosen times (Fig. 5.13).

    Returns
    -------
    pores : DataFrame
        ``time_s, z_front_m`` and the :func:`analysis.pore_sizes.matched_pores` columns, small pores only.
    slabs : DataFrame
        ``time_s, z_front_m`` and :func:`analysis.pore_sizes.ratio_by_height` columns.
    """
    pores, slabs = [], []
    if index.empty:
        return pd.DataFrame(), pd.DataFrame()
    first = first if first is not None else runs.load_snapshot(index["path"].iloc[0])
    if not runs.has_cells(first):
        return pd.DataFrame(), pd.DataFrame()
    z0 = np.asarray(first["cell_centre_m"], float)[:, 2]
    width = options.height_bin or (float(h0) if h0 else float(np.ptp(z0))) / 20.0
    for t in times_s:
        i = runs.nearest_snapshot(index, t)
        if i == 0:
            continue
        snap = runs.load_snapshot(index["path"].iloc[i])
        if not runs.has_cells(snap):
            continue
        zf = snapshot_front(snap)
        small = pore_sizes.small_pores(
            pore_sizes.matched_pores(first, snap, options.rules, options.match_distance), options.small_pore
        )
        p = small.copy()
        p.insert(0, "z_front_m", zf)
        p.insert(0, "time_s", float(snap["time_s"]))
        pores.append(p)
        s = pore_sizes.ratio_by_height(small, width)
        s.insert(0, "z_front_m", zf)
        s.insert(0, "time_s", float(snap["time_s"]))
        slabs.append(s)
    cat = lambda x: pd.concat(x, ignore_index=True) if x else pd.DataFrame()  # noqa: E731
    return cat(pores), cat(slabs)


def fragment_table(index: pd.DataFrame) -> pd.DataFrame:
    """Fragment sizes (particles) of the contact graph per snapshot, largest first.

    Returns
    -------
    DataFrame
        ``snapshot, time_s, rank, size, n_particles, released_fraction`` (one row per fragment).
    """
    rows = []
    for _, row in index.iterrows():
        snap = runs.load_snapshot(row["path"])
        n = len(np.asarray(snap["radius_m"]))
        s = fragments.fragment_summary(n, snap["contact_pair"])
        sizes = fragments.fragment_size_distribution(s["labels"])
        rows.append(
            pd.DataFrame(
                {
                    "snapshot": int(row["snapshot"]),
                    "time_s": float(snap["time_s"]),
                    "rank": np.arange(len(sizes)),
                    "size": sizes,
                    "n_particles": n,
                    "released_fraction": s["released_fraction"],
                }
            )
        )
    return (
        pd.concat(rows, ignore_index=True)
        if rows
        else pd.DataFrame(columns=["snapshot", "time_s", "rank", "size", "n_particles", "released_fraction"])
    )


def initial_geometry(snap: dict) -> tuple[float, float]:
    """Radius and thickness of a tablet snapshot from its attached particles [m]."""
    p = np.asarray(snap["position_m"], float)
    r = np.asarray(snap["radius_m"], float)
    att = np.asarray(snap.get("in_largest_fragment", np.ones(len(r), bool)), bool)
    p, r = p[att], r[att]
    c = np.median(p[:, :2], axis=0)
    radius = float((np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) + r).max())
    return radius, float((p[:, 2] + r).max() - (p[:, 2] - r).min())


def voxel_tables(index: pd.DataFrame, key: pd.DataFrame, voxel_size: float, first: dict | None = None):
    """Cuboid voxel analysis: maps at the key times, z profiles and cuboid porosity at every snapshot.

    The cuboid's size comes from the first snapshot's tablet (:func:`measures.voxels.central_cuboid`);
    at each snapshot it is centred on that snapshot's tablet: median x, y of the attached particles
    (``in_largest_fragment``), in z midway between their lowest sphere bottom and ``z_top_m``.

    Returns
    -------
    maps : dict
        ``{label: {"x"|"y"|"z": (map, extent)}}``, ``extent`` = (h_lo, h_hi, v_lo, v_hi) [m] of the map's
        horizontal (first remaining axis) and vertical (second) coordinates.
    profiles : DataFrame
        ``snapshot, time_s, z_front_m, z_m, porosity``.
    cuboid : DataFrame
        ``snapshot, time_s, porosity_cuboid, porosity_cuboid_wetted`` (slices above the front; NaN if none).
    """
    from measures import voxels

    first = first if first is not None else runs.load_snapshot(index["path"].iloc[0])
    R0, H0 = initial_geometry(first)
    key_rows = {}  # snapshot row -> its labels (t0 and half can share a snapshot)
    for s_, lab in zip(key["snapshot"], key["label"]):
        key_rows.setdefault(int(s_), []).append(lab)
    maps, prof, cub = {}, [], []
    for i, row in index.iterrows():
        snap = first if i == 0 else runs.load_snapshot(row["path"])
        p = np.asarray(snap["position_m"], float)
        r = np.asarray(snap["radius_m"], float)
        att = np.asarray(snap.get("in_largest_fragment", np.ones(len(r), bool)), bool)
        lo, hi = voxels.central_cuboid(R0, H0, voxels.tablet_centre(p[att], r[att], snap.get("z_top_m")))
        void = voxels.void_image(p, r, lo, hi, voxel_size)
        zf = snapshot_front(snap)
        pr = voxels.porosity_profile(void, lo[2], voxel_size)
        pr.insert(0, "z_front_m", zf)
        pr.insert(0, "time_s", float(snap["time_s"]))
        pr.insert(0, "snapshot", int(row["snapshot"]))
        prof.append(pr)
        wet = pr["z_m"].to_numpy() >= zf
        cub.append(
            {
                "snapshot": int(row["snapshot"]),
                "time_s": float(snap["time_s"]),
                "porosity_cuboid": voxels.porosity(void),
                "porosity_cuboid_wetted": float(pr["porosity"].to_numpy()[wet].mean()) if wet.any() else float("nan"),
            }
        )
        if i in key_rows:
            m = voxels.cumulative_porosity_maps(void)
            n = void.shape
            top = lo + np.asarray(n) * voxel_size
            ext = {
                "x": (lo[1], top[1], lo[2], top[2]),
                "y": (lo[0], top[0], lo[2], top[2]),
                "z": (lo[0], top[0], lo[1], top[1]),
            }
            for lab in key_rows[i]:
                maps[lab] = {ax: (m[ax], np.asarray(ext[ax], float)) for ax in m}
        del void
    return maps, pd.concat(prof, ignore_index=True), pd.DataFrame(cub)


def _map_frame(arr, extent, axes) -> pd.DataFrame:
    """A map as a table: first column the row coordinate, header the column coordinates [m]."""
    nr, nc = arr.shape
    rows = extent[0] + (np.arange(nr) + 0.5) * (extent[1] - extent[0]) / nr
    cols = extent[2] + (np.arange(nc) + 0.5) * (extent[3] - extent[2]) / nc
    df = pd.DataFrame(np.round(arr, 5), columns=[f"{axes[1]}={c:.6e}" for c in cols])
    df.insert(0, f"{axes[0]}_m", rows)
    return df


def analyse_run(run, options: AnalysisOptions = AnalysisOptions(), write=True) -> RunAnalysis:
    """Analyse one disintegration run folder; write the tables to ``<run>/analysis/`` when ``write``.

    Parameters
    ----------
    run : path-like
        Disintegration run folder (``docs/run_format.md``).
    options : AnalysisOptions
    write : bool

    Returns
    -------
    RunAnalysis
    """
    run = Path(run)
    ts = runs.load_timeseries(run)
    index = runs.snapshot_index(run)
    key = key_times(ts, index, runs.load_manifest(run).get("parameters", {}).get("stop_rel_tol", MAX_REL_TOL))
    first = runs.load_snapshot(index["path"].iloc[0]) if not index.empty else None
    key_snaps = {}
    for _, k in key.iterrows():
        key_snaps[k["label"]] = (
            float(k["time_s"]),
            first if int(k["snapshot"]) == 0 else runs.load_snapshot(k["path"]),
        )
    psd = psd_table(key_snaps, options.rules)
    depth = ps_ratio_depth(index, options, first)
    h_times = options.height_times_s
    if h_times is None:
        h_times = [float(t) for lab, t in zip(key["label"], key["time_s"]) if lab != "t0"]
        h_times = sorted(set(h_times))
    h0 = initial_geometry(first)[1] if first is not None else None
    pores, slabs = ps_ratio_height(index, h_times, options, first, h0)
    frag = fragment_table(index)
    res = RunAnalysis(run, key, psd, depth, pores, slabs, frag)
    if options.voxels and first is not None:
        res.voxel_size = options.voxel()
        res.maps, res.porosity_profile, res.cuboid_porosity = voxel_tables(index, key, res.voxel_size, first)
    if write:
        out = run / runs.ANALYSIS_DIR
        tables = {
            "key_times.csv": key,
            "psd.csv": psd,
            "ps_ratio_depth.csv": depth,
            "ps_ratio_height_pores.csv": pores,
            "ps_ratio_height.csv": slabs,
            "fragments.csv": frag,
            "porosity_profile.csv": res.porosity_profile,
            "cuboid_porosity.csv": res.cuboid_porosity,
        }
        for name, df in tables.items():
            if df is not None:
                res.files.append(write_csv(out / name, df))
        names = {"x": ("y", "z"), "y": ("x", "z"), "z": ("x", "y")}
        for lab, by_axis in res.maps.items():
            for ax, (arr, ext) in by_axis.items():
                res.files.append(write_csv(out / f"porosity_map_{ax}_{lab}.csv", _map_frame(arr, ext, names[ax])))
    return res
