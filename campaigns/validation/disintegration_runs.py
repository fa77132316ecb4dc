"""The disintegration validation (Table 5.3 formulations, power-law and model fronts, reduced and thesis scale): the
runs and the section (``python -m campaigns.validation disintegration``)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import params
from measures.curves import normalised_time
from measures.voxels import porosity_inside_cylinder, voxel_box_corner_fraction
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import finished_with, load_manifest

from ..plans import Record
from ..sections import SECTIONS, SectionWouldLose, md_table
from .compaction_runs import COMPACTION_REDUCED_SCALE

DISINTEGRATION_COLUMNS = [
    "formulation",
    "c_ccs_pct",
    "eps0_pct",
    "liquid_mode",
    "particles",
    "t_max_s",
    "t_star_max",
    "released_fraction",
    "dem_steps",
    "wall_s",
]


def disintegration_plan(compaction_dir: Path, workdir: Path, full_scale: bool = True) -> dict:
    """The validation disintegrations: every Table 5.3 formulation x {power law, model} on its reduced-scale
    validation compact, plus PH101 15 % with the power-law front on the full-scale compact.

    Every run uses the defaults of ``yade_scripts/disintegrate.py`` (quasi-static scheme, stop after the
    swelling maximum, at most 60 s) and ``resume=1``, so an interrupted validation continues where it stopped.
    """
    plan = {}
    for name in params.load_formulations():
        for mode in ("power_law", "model"):
            plan[f"{name}_{mode}_scale{COMPACTION_REDUCED_SCALE}"] = {
                "state": str(compaction_dir / f"{name}_scale{COMPACTION_REDUCED_SCALE}"),
                "liquid_mode": mode,
            }
    if full_scale:  # last: it takes hours
        plan["PH101_e15_power_law_full"] = {"state": str(compaction_dir / "PH101_e15_full"), "liquid_mode": "power_law"}
    for name, p in plan.items():
        p.update(out=str(workdir / name), resume=True)
    return plan


DISINTEGRATION_REPORTED = [
    "stop_reason",
    "swelling_max_um",
    "wetted_at_t_max",
    "t_max_thickness_s",
    "thickness_swelling_max_um",
    "thickness_max_confirmed",
    "porosity_box",
    "dt_safety",
    "radius_step_minor",
    "peak_rss_mb",
    "scheme_revisions",
    "git_commit",
]
"""Columns of the docs/validation.md table beyond the CSV's DISINTEGRATION_COLUMNS."""


CSV = SECTIONS / "disintegration.csv"
CSV_COLUMNS = DISINTEGRATION_COLUMNS + DISINTEGRATION_REPORTED + ["run"]
"""The committed table: every column of the section's, and the run's name (the key of the record of runs whose
folders are gone, :class:`campaigns.plans.Record`)."""


def disintegration_runs(
    compaction_dir: Path,
    workdir: Path,
    jobs: int = 2,
    reuse_only: bool = False,
    only: str | None = None,
    threads: int = 1,
    record: Record | None = None,
):
    """Run (or reuse) the validation disintegrations; returns the table and the names still missing.

    ``only`` (a substring of the run names) restricts what is *run*; the table reports every finished run,
    and a run whose folder is gone from ``record`` (default: the committed table, :data:`CSV`).
    A run whose compact is missing is skipped and listed (``make validate-compaction`` makes them).
    """
    record = record or Record(CSV, "run", measured="dem_steps")
    from concurrent.futures import ThreadPoolExecutor

    from launch.process import run_script

    plan = disintegration_plan(compaction_dir, workdir)

    def one(item):
        name, p = item
        if (
            reuse_only
            or finished_with(Path(p["out"]), p) is not None
            or (only and only not in name)
            or not (Path(p["state"]) / "manifest.json").exists()
        ):
            return
        res = run_script("disintegrate.py", p, workdir / f"{name}.job", threads=threads)
        if res.returncode != 0:
            print(f"disintegration {name} failed (exit {res.returncode}); see {res.stdout_path}", file=sys.stderr)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(one, plan.items()))
    rows, missing = [], []
    for name, p in plan.items():
        run = Path(p["out"])
        if not finished_with(run, p) is not None:
            kept = record.get(name)
            if not kept:
                missing.append(name)
            rows += kept
            continue
        man = load_manifest(run, required=True)
        r = man["results"]
        f = params.load_formulation(man["compaction"]["formulation"])
        ts = pd.read_csv(run / "timeseries.csv")
        thick_t_max, thick_max, thick_confirmed = thickness_maximum(
            run, man["parameters"].get("stop_rel_tol", 0.01), ts
        )
        wetted_at_max = float(np.interp(r["t_max_s"], ts["time_s"], ts["wetted_fraction"]))
        rows.append(
            {
                "formulation": man["compaction"]["formulation"],
                "c_ccs_pct": round(100 * f.c_ccs, 1),
                "eps0_pct": round(100 * r["eps0"], 2),
                "liquid_mode": p["liquid_mode"],
                "particles": int(sum(r["particles"].values())),
                "t_max_s": round(r["t_max_s"], 3),
                "t_star_max": round(r["t_star_max"], 5),
                "released_fraction": round(r["released_fraction_final"], 4),
                "dem_steps": man["dem_steps"],
                "wall_s": round(man["wall_s"], 1),
                "stop_reason": r["stop_reason"],
                "swelling_max_um": round(1e6 * r["swelling_max_m"], 2),
                "wetted_at_t_max": round(wetted_at_max, 3),
                "t_max_thickness_s": round(thick_t_max, 3),
                "thickness_swelling_max_um": round(1e6 * thick_max, 2),
                "thickness_max_confirmed": thick_confirmed,
                "run": name,
                # where eps0 was measured (disintegration.config: runs before the parameter used the thesis's box)
                "porosity_box": man["parameters"].get("porosity_box", "thesis"),
                "dt_safety": man["parameters"].get("dt_safety"),
                # the CCS particles' macro-step bound (None in runs before it existed: the main bound, 1 %)
                "radius_step_minor": man["parameters"].get("radius_step_minor") or man["parameters"].get("radius_step"),
                "peak_rss_mb": round(r["peak_rss_mb"]) if r.get("peak_rss_mb") else None,
                # numerics revision of every segment (disintegration.config.SCHEME_REVISION; unrecorded: 1)
                "scheme_revisions": "+".join(
                    str(v) for v in r.get("scheme_revisions_all_segments", [r.get("scheme_revision", 1)])
                ),
                "git_commit": man["git_commit"][:12],
            }
        )
    return pd.DataFrame(rows, columns=DISINTEGRATION_COLUMNS + ["run"] + DISINTEGRATION_REPORTED), missing


def thickness_maximum(run: Path, rel_tol: float, ts: pd.DataFrame | None = None) -> tuple[float, float, bool]:
    """Time [s] and size [m] of the maximum of the two-face thickness swelling of a finished run, and whether
    it is confirmed (the runs stop on the front-face rule: a maximum in the last tenth of the run is not).
    ``ts``: the run's time series, if already read."""
    from measures.curves import swelling_maximum, thickness_swelling

    ts = pd.read_csv(run / "timeseries.csv") if ts is None else ts
    ok = np.isfinite(ts["front_probe_z_m"]) & np.isfinite(ts["back_probe_z_m"])
    if ok.sum() < 2:
        return math.nan, math.nan, False
    t = ts.loc[ok, "time_s"].to_numpy()
    h = thickness_swelling(ts.loc[ok, "front_probe_z_m"], ts.loc[ok, "back_probe_z_m"])
    t_max, h_max = swelling_maximum(t, h, rel_tol)
    return t_max, h_max, bool(t_max < t[0] + 0.9 * (t[-1] - t[0]))


def _thickness_note(table: pd.DataFrame) -> str:
    """Which runs' thickness maximum is not confirmed (in the last tenth of the run)."""
    if not len(table):
        return ""
    late = table[~table["thickness_max_confirmed"].astype(bool)]
    if not len(late):
        return ""
    names = ", ".join(f"{r.formulation} {r.liquid_mode}" for r in late.itertuples())
    return (
        f"The thickness is still rising in the last tenth of the run (`thickness_max_confirmed` false) in: {names}.\n\n"
    )


def eps0_in_cylinder(run: Path) -> float | None:
    """A disintegration run's initial voxel porosity with the box corners outside the tablet removed [-].

    The driver measures ``eps0`` in the thesis's box (the tablet's bounding square shrunk by
    ``voxel_box_shrink_d50`` D50), whose corners lie outside a wide tablet and count as pore
    (:func:`voxel_box_corner_fraction`); the tablet radius is the first row's ``tablet_radius_m``.
    None when the run folder lacks what is needed.
    """
    try:
        man = load_manifest(run, required=True)
        if man["parameters"].get("porosity_box", "thesis") == "in_cylinder":
            return float(man["results"]["eps0"])  # measured so already
        radius = float(pd.read_csv(run / "timeseries.csv", nrows=1)["tablet_radius_m"].iloc[0])
    except (OSError, KeyError, ValueError, IndexError):
        return None
    d50 = params.main_d50(man["compaction"]["formulation"])
    shrink = float(man["parameters"]["voxel_box_shrink_d50"]) * d50
    return porosity_inside_cylinder(float(man["results"]["eps0"]), voxel_box_corner_fraction(radius, shrink))


def scale_text(table: pd.DataFrame, workdir: Path | None = None) -> str:
    """The thesis-scale PH101 15 % run beside its reduced-scale counterpart (same formulation and front), as
    measured."""
    if not len(table):
        return ""
    full = table[table["run"] == "PH101_e15_power_law_full"]
    red = table[table["run"] == f"PH101_e15_power_law_scale{COMPACTION_REDUCED_SCALE}"]
    if not (len(full) and len(red)):
        return ""
    f, r = full.iloc[0], red.iloc[0]
    cyl = None
    if workdir is not None:
        pair = (eps0_in_cylinder(workdir / f.run), eps0_in_cylinder(workdir / r.run))
        cyl = pair if None not in pair else None
    return (
        f"Thesis scale against reduced scale (PH101 15 %, power-law front): {f.particles} against {r.particles} "
        f"spheres, T*_max {f.t_star_max:.4g} against {r.t_star_max:.4g} (t_max {f.t_max_s:.3g} against "
        f"{r.t_max_s:.3g} s), front-face maximum {f.swelling_max_um:.0f} against {r.swelling_max_um:.0f} um reached "
        f"at {100 * f.wetted_at_t_max:.0f} % against {100 * r.wetted_at_t_max:.0f} % wetted, thickness maximum "
        f"{f.thickness_swelling_max_um:.0f} against {r.thickness_swelling_max_um:.0f} um "
        f"({'confirmed' if f.thickness_max_confirmed else 'not confirmed'} against "
        f"{'confirmed' if r.thickness_max_confirmed else 'not confirmed'}). The two are not a clean scale test: the "
        f"compacts' voxel porosity in the thesis's box is {f.eps0_pct:.1f} % against {r.eps0_pct:.1f} %"
        + (
            f" (inside the cylinder {100 * cyl[0]:.1f} % against {100 * cyl[1]:.1f} %: the full-scale box's corners "
            "lie outside the tablet, see the compaction section)"
            if cyl
            else " (see the compaction section)"
        )
        + f", and the runs differ in numerics (scheme revisions {f.scheme_revisions} against {r.scheme_revisions}, "
        f"dt_safety {f.dt_safety} against {r.dt_safety}).\n\n"
    )


def thesis_trends(table: pd.DataFrame) -> list[str]:
    """The chapter-5/6 trends of the time to maximum swelling, checked on the finished reduced-scale runs.

    Thesis (sections 5.3, 6.4, Figure 6.10): T*_max increases with decreasing porosity (PH101 10 % > 15 % > 22 %),
    and at about 15 % porosity the 8 % CCS tablet needs about twice the time of the 2 % one.
    """
    out = []
    reduced = table[~table["run"].str.endswith("_full")] if len(table) else table
    for mode in ("power_law", "model"):
        sub = reduced[reduced["liquid_mode"] == mode].set_index("formulation") if len(reduced) else reduced
        por = [f for f in ("PH101_e10", "PH101_e15", "PH101_e22") if f in sub.index]
        if len(por) >= 2:
            vals = [float(sub.loc[f, "t_star_max"]) for f in por]
            holds = all(a > b for a, b in zip(vals, vals[1:]))
            window = [
                f
                for f in por
                if "stop_reason" in sub.columns and sub.loc[f, "stop_reason"] != "swelling maximum passed"
            ]
            out.append(
                f"{mode}: T*_max "
                + " > ".join(f"{f}{'*' if f in window else ''} {v:.4g}" for f, v in zip(por, vals))
                + " expected (porosity ordering); "
                + ("it holds" if holds else "it does NOT hold")
                + (
                    " (* stopped at end_time: the largest swelling inside the window, not a confirmed maximum)."
                    if window
                    else "."
                )
            )
        else:
            out.append(
                f"{mode}: porosity ordering of T*_max not checkable yet ({len(por)} of the three PH101 runs finished)."
            )
        if {"PH101_CCS2", "PH101_CCS8"} <= set(sub.index):
            ratio = float(sub.loc["PH101_CCS8", "t_star_max"]) / float(sub.loc["PH101_CCS2", "t_star_max"])
            line = f"{mode}: T*_max(CCS 8 %) / T*_max(CCS 2 %) = {ratio:.2f} (thesis: about 2)"
            if "wetted_at_t_max" in sub.columns:
                w2, w8 = (float(sub.loc[f, "wetted_at_t_max"]) for f in ("PH101_CCS2", "PH101_CCS8"))
                line += (
                    f"; the front had wetted {100 * w8:.0f} % of the 8 % tablet at its front-face maximum, "
                    f"{100 * w2:.0f} % of the 2 % one"
                )
                if "t_max_thickness_s" in sub.columns:
                    t2, t8 = (float(sub.loc[f, "t_max_thickness_s"]) for f in ("PH101_CCS2", "PH101_CCS8"))
                    c2, c8 = (bool(sub.loc[f, "thickness_max_confirmed"]) for f in ("PH101_CCS2", "PH101_CCS8"))
                    if c2:  # an unconfirmed 8 % maximum is a lower bound of its time
                        line += (
                            "; on the two-face thickness the ratio of the times of maximum is "
                            f"{'' if c8 else 'at least '}{t8 / t2:.2f}"
                        )
            out.append(line + ".")
        else:
            out.append(f"{mode}: CCS 8 % / 2 % ratio not checkable yet.")
    return out


def rigid_drift(run: Path) -> dict:
    """How far a free tablet moved as a whole during a run, from its snapshots [um].

    Returns the largest distance from its start of the mean height of the particle centres
    (``centroid_drift_um``) and of the centre of physical mass (``mass_centroid_drift_um``, nan for
    snapshots without ``mass_kg``), and the largest distance of the top and bottom particle centres
    from theirs (``top_rise_um``, ``bottom_drop_um``).
    """
    from measures.probes import centroid_z

    run = Path(run)
    idx = pd.read_csv(run / "snapshots" / "index.csv")
    zc, zm, top, bot = [], [], [], []
    for f in idx["file"]:
        with np.load(run / f) as snap:
            pos = snap["position_m"]
            zc.append(centroid_z(pos))
            zm.append(centroid_z(pos, snap["mass_kg"]) if "mass_kg" in snap.files else math.nan)
            top.append(float(pos[:, 2].max()))
            bot.append(float(pos[:, 2].min()))
    zc, zm, top, bot = (np.asarray(v) for v in (zc, zm, top, bot))
    return {
        "centroid_drift_um": float(1e6 * np.max(np.abs(zc - zc[0]))),
        "mass_centroid_drift_um": float(1e6 * np.max(np.abs(zm - zm[0]))),
        "top_rise_um": float(1e6 * np.max(top - top[0])),
        "bottom_drop_um": float(1e6 * np.max(bot[0] - bot)),
    }


THICKNESS_RERUNS = PROJECT_ROOT / "runs" / "validation_thickness"
"""Reruns of validation runs with ``stop_measure = "thickness"`` (same compact and front, run to the thickness
maximum)."""


THICKNESS_RERUNS_CSV = SECTIONS / "disintegration_thickness_reruns.csv"
"""The finished thickness-stopped reruns, one row each (:func:`thickness_rerun_rows`), for the size table of
:mod:`campaigns.ccs_trend`; committed, so it outlives the run folders."""

THICKNESS_RERUN_COLUMNS = [
    "formulation",
    "liquid_mode",
    "particles",
    "t_max_thickness_s",
    "t_star_max_thickness",
    "thickness_swelling_max_um",
    "t_max_s",
    "t_star_max",
    "swelling_max_um",
    "dem_steps",
    "git_commit",
    "run",
]


def _thickness_reruns(reruns: Path):
    """(manifest path, manifest) of every finished run in ``reruns`` that stopped on the thickness."""
    for man_path in sorted(reruns.glob("*/manifest.json")) if reruns.exists() else []:
        man = load_manifest(man_path.parent, required=True)
        if man["parameters"].get("stop_measure") == "thickness":
            yield man_path, man


def thickness_rerun_rows(reruns: Path = THICKNESS_RERUNS) -> pd.DataFrame:
    """One row per finished thickness-stopped rerun in ``reruns`` (:data:`THICKNESS_RERUN_COLUMNS`; SI seconds,
    micrometres), the thickness maximum confirmed by the rerun's own stop rule."""
    rows = []
    for man_path, man in _thickness_reruns(reruns):
        r = man["results"]
        rows.append(
            {
                "formulation": man["compaction"]["formulation"],
                "liquid_mode": man["parameters"]["liquid_mode"],
                "particles": int(sum(r["particles"].values())),
                "t_max_thickness_s": r["t_max_thickness_s"],
                "t_star_max_thickness": r["t_star_max_thickness"],
                "thickness_swelling_max_um": round(1e6 * r["thickness_swelling_max_m"], 2),
                "t_max_s": r["t_max_s"],
                "t_star_max": r["t_star_max"],
                "swelling_max_um": round(1e6 * r["swelling_max_m"], 2),
                "dem_steps": man["dem_steps"],
                "git_commit": man["git_commit"][:12],
                "run": man_path.parent.name,
            }
        )
    return pd.DataFrame(rows, columns=THICKNESS_RERUN_COLUMNS)


def thickness_rerun_text(workdir: Path, table: pd.DataFrame, reruns: Path = THICKNESS_RERUNS) -> str:
    """The finished thickness-stopped reruns, and for PH101 + 8 % CCS the 8 % / 2 % ratio of thickness T*_max
    against the 2 % run's confirmed thickness maximum (measured; empty without reruns)."""
    parts = []
    for man_path, man in _thickness_reruns(reruns):
        r = man["results"]
        form, mode = man["compaction"]["formulation"], man["parameters"]["liquid_mode"]
        text = (
            f"{form} ({mode} front, {int(sum(r['particles'].values()))} spheres, run again to its thickness maximum: "
            "`"
            f"{man_path.parent.relative_to(PROJECT_ROOT) if man_path.is_relative_to(PROJECT_ROOT) else man_path.parent}"
            f"`): thickness maximum {1e6 * r['thickness_swelling_max_m']:.0f} um at {r['t_max_thickness_s']:.3g} s "
            f"(T* {r['t_star_max_thickness']:.4g}), front-face maximum {1e6 * r['swelling_max_m']:.0f} um at "
            f"{r['t_max_s']:.3g} s (T* {r['t_star_max']:.4g}), {man['dem_steps']:,} DEM steps, "
            f"{man['wall_s'] / 60:.0f} min"
        )
        ref = table[(table["formulation"] == "PH101_CCS2") & (table["liquid_mode"] == mode)] if len(table) else table
        if form == "PH101_CCS8" and len(ref) and bool(ref.iloc[0]["thickness_max_confirmed"]):
            ref_man = load_manifest(workdir / ref.iloc[0]["run"], required=True)["results"]
            t2 = float(
                normalised_time(
                    float(ref.iloc[0]["t_max_thickness_s"]), ref_man["diffusivity_for_t_star_m2_s"], ref_man["h0_m"]
                )
            )
            text += (
                f"; on the thickness, T*_max(CCS 8 %) / T*_max(CCS 2 %) = {r['t_star_max_thickness'] / t2:.2f} "
                "(thesis: about 2)"
            )
        parts.append(text + ".")
    return ("Thickness-stopped reruns: " + " ".join(parts) + "\n\n") if parts else ""


def _rigid_text(workdir: Path, table: pd.DataFrame) -> str:
    """Rigid-body position of the free tablets (rigid_drift of every finished run), as measured."""
    rows = []
    for r in table.itertuples():
        run = workdir / r.run
        if (run / "snapshots" / "index.csv").exists():
            rows.append(
                {
                    "run": r.run,
                    **{k: round(v, 1) for k, v in rigid_drift(run).items()},
                    "thickness_swelling_max_um": r.thickness_swelling_max_um,
                    "swelling_max_um": r.swelling_max_um,
                }
            )
    if not rows:
        return ""
    df = pd.DataFrame(rows)
    return (
        "Position of the tablet as a whole: the simulated tablet floats free, and a relaxed packing is in "
        "equilibrium wherever it sits, so how much of the expansion shows at the front face and how much at the back "
        "face is set by the relaxation's numerics, not by the physics (the DEM masses are numerical and local "
        "damping does not conserve momentum). Measured on the snapshots of every finished run: the mean height of "
        f"the particle centres stayed within {df.centroid_drift_um.max():.1f} um of its start (`centroid_drift_um`), "
        f"while the centre of physical mass moved by up to {df.mass_centroid_drift_um.max():.1f} um and the thickness "
        f"grew by up to {df.thickness_swelling_max_um.max():.0f} um (`top_rise_um`, `bottom_drop_um`: the largest "
        "rise of the highest and drop of the lowest particle centre). The front-face maximum of a free tablet "
        "depends on where this convention puts the tablet; the two-face thickness does not, and it is the quantity "
        "to set against a measurement that holds the back face.\n\n" + md_table(df)
    )


def wetted_porosity_comparison(run_dirs: dict) -> pd.DataFrame:
    """Wetted porosity from the pore cells (the thesis's, Eq. 6.x input) against the voxel porosity of the
    same wetted part, over the updates of each finished run where both were computed."""
    rows = []
    for name, d in run_dirs.items():
        ts_path = Path(d) / "timeseries.csv"
        if not ts_path.exists():
            continue
        ts = pd.read_csv(ts_path)
        both = ts.dropna(subset=["eps_wetted_cells", "porosity_voxel_wetted"])
        both = both[both.front_depth_m > 0]
        if both.empty:
            continue
        diff = both.eps_wetted_cells - both.porosity_voxel_wetted
        rows.append(
            {
                "run": name,
                "updates_compared": len(both),
                "eps_cells_mean_pct": round(100 * both.eps_wetted_cells.mean(), 2),
                "eps_voxel_mean_pct": round(100 * both.porosity_voxel_wetted.mean(), 2),
                "cells_minus_voxel_pp_mean": round(100 * diff.mean(), 2),
                "cells_minus_voxel_pp_min": round(100 * diff.min(), 2),
                "cells_minus_voxel_pp_max": round(100 * diff.max(), 2),
            }
        )
    return pd.DataFrame(rows)


def _wetted_text(workdir: Path, table: pd.DataFrame) -> str:
    runs = {r.run: workdir / r.run for r in table.itertuples()}
    bench = PROJECT_ROOT / "runs" / "bench_schemes" / "quasistatic"
    if bench.exists():
        runs["bench_schemes/quasistatic"] = bench
    cmp_ = wetted_porosity_comparison(runs)
    if cmp_.empty:
        return "Wetted porosity, cells against voxels: no finished run with both yet."
    return (
        "Wetted porosity, pore cells against voxels (every finished run, updates where both were computed): "
        "`eps_wetted_cells` is the thesis's per-cell porosity (solid angles of the four spheres of each Delaunay "
        "cell, cells with porosity in [0, 0.5] and inscribed radius <= 100 um, unweighted mean as the appendix "
        "script); `porosity_voxel_wetted` is `voxelPorosity`-style voxel counting of the union of spheres in the "
        "wetted slab. In these compacts neighbours overlap by a good fraction of their radius, and the solid-angle "
        "sum counts each overlap lens twice, so the cell porosity is biased low; the voxel value is the void "
        "fraction a mass-and-volume measurement would see. The model front uses "
        'the cells by default (`wetted_porosity = "cells"`, as the thesis) and the voxels with '
        '`wetted_porosity = "voxel"`.\n\n' + md_table(cmp_)
    )


def progress_text(workdir: Path, missing: list) -> str:
    """Where the unfinished runs stand: the last row of each one's newest checkpoint (measured, not a result)."""
    from runfolder.checkpoint import latest_checkpoint

    parts = []
    for name in missing:
        ck = latest_checkpoint(workdir / name)
        if ck is None or not (ck / "timeseries.csv").exists():
            continue
        ts = pd.read_csv(ck / "timeseries.csv")
        if ts.empty:
            continue
        last = ts.iloc[-1]
        parts.append(
            f"{name} at t = {last.time_s:.2f} s (update {int(last['update'])}, {100 * last.wetted_fraction:.0f} % "
            f"wetted, front-face swelling {1e6 * last.swelling_m:.1f} um, {int(last.dem_steps)} DEM steps)"
        )
    return (" Checkpoints of the unfinished runs: " + "; ".join(parts) + ".") if parts else ""


def disintegration_section(
    compaction_dir: Path,
    workdir: Path,
    jobs: int = 2,
    reuse_only: bool = False,
    only: str | None = None,
    threads: int = 1,
    record: Record | None = None,
) -> str:
    """The section from the finished runs; refused (:class:`SectionWouldLose`) while a run of the committed table
    (``record``, default :data:`CSV`) has no folder here, since its paragraphs are computed from the folders."""
    record = record or Record(CSV, "run", measured="dem_steps")
    table, missing = disintegration_runs(compaction_dir, workdir, jobs, reuse_only, only, threads, record)
    if record.used:  # checked before anything is written
        raise SectionWouldLose(
            f"{len(record.used)} of the committed table's runs have no folder under {workdir} "
            f"({', '.join(record.used)}): the section's paragraphs computed from the run folders (position of the "
            "tablet, wetted porosity, the thesis-scale comparison, the thickness rerun) would be lost. Regenerate it "
            "where the runs are, or run them again (`make validate-disintegration`); nothing was written."
        )
    write_csv(CSV, table[CSV_COLUMNS])
    reruns = thickness_rerun_rows()
    if len(reruns):  # kept otherwise: the reruns are not part of the plan, so their folders may be gone
        write_csv(THICKNESS_RERUNS_CSV, reruns)
    done = f"{len(table)} of {len(table) + len(missing)} planned runs are finished."
    todo = (
        f" Not finished yet (the command runs them, resuming from their checkpoints): {', '.join(missing)}."
        if missing
        else ""
    )
    todo += progress_text(workdir, missing)
    body = md_table(table[DISINTEGRATION_COLUMNS + DISINTEGRATION_REPORTED]) if len(table) else "(no finished run yet)"
    trends = "\n".join(f"- {t}" for t in thesis_trends(table))
    return f"""## Disintegration (Table 5.3 formulations, power-law and model fronts)

Generated by `make validate-disintegration` (`python -m campaigns.validation disintegration`): every
Table 5.3 formulation on its reduced-scale validation compact ({COMPACTION_REDUCED_SCALE:g} of the thesis
particle counts, from `make validate-compaction`) with the power-law front of Table 5.6 and with the
chapter-6 model front (z from Table 6.4), plus PH101 15 % with the power-law front on the full-scale
compact; quasi-static default scheme, stopped once the front-face swelling has passed its maximum (or at
60 s). `t_max_s` is the time of the swelling maximum, `t_star_max` = t_max D / H0^2 (Eq. 5.14),
`released_fraction` the share of spheres without contacts at the end. Numbers in
`docs/validation/disintegration.csv`.

{body}

{done}{todo}

{_thickness_note(table)}{thickness_rerun_text(workdir, table)}{scale_text(table, workdir)}\
`t_max_s` and `swelling_max_um` are of the front-face swelling, which is what the thesis's DEM records
(section 5.2.3); `wetted_at_t_max` is the fraction of particles the front had reached at that time. The simulated \
tablet floats free, so swelling deep in the tablet also pushes the back face
down; `t_max_thickness_s` and `thickness_swelling_max_um` are the maximum of the thickness between the
front- and back-face probes (`measures.curves.thickness_swelling`, computed from each run's time series with
the same 1 % tolerance), the closer analogue of the flow-cell signal, which the thesis says reflects both faces.

`eps0_pct` is the initial voxel porosity as each run measured it, in the box named by `porosity_box`: "thesis" is the
thesis's box, whose corners reach outside the cylindrical tablet and count as pore (every run here predates the
`in_cylinder` default; the thesis-scale paragraph above gives the difference).
`peak_rss_mb` is the peak memory of the run's (last) YADE process, recorded since 2026-12-13 (empty for older runs).
`dt_safety` is the relaxation time-step factor of each run (0.45 since e176d94; 0.3 before: the schemes
section measures what the difference costs and changes). `radius_step_minor` is the macro-step
bound of the CCS particles (4 % since 42a2869, see the schemes section; it does not act in the PH101-only
runs; runs from before it existed show the main bound, 1 %, which then held for the CCS particles too). \
`scheme_revisions` lists the quasi-static numerics of every
segment of a run: 1 kept the DEM time step its process started with, 2 recomputes it from the growing
masses after every update (about 2x larger once CCS particles have swollen; a run resumed under
revision 1 also restarted with the larger step, which on PH101 + 2 % CCS halved the relaxation steps per
update with the same swelling to 0.01 um), 3 also ends a relaxation once the mean residual force is below
`relax_tol` x 0.1 x the compact's mean contact force (`relax_force_floor`: in the loosened CCS tablets
the contact forces fell to 1e-4 of the compact's and revision 2's relaxations hit their 5,000-step cap; from
the PH101 + 5 % CCS checkpoint at 15.5 s the floor took 300-375 steps per update for the same front-face
swelling to 0.006 um). Runs that started before b814d90 stopped
without the rule's minimum wait of one particle swelling time after the maximum (`stop_min_hold`, which only
matters when the maximum comes early, as in thin tablets). The thesis reports these times only
as trends (Figures 5.7, 6.10); they are checked on the finished runs:

{trends}

{_rigid_text(workdir, table)}

{_wetted_text(workdir, table)}
"""
