"""Compaction against Table 5.8 measured inside the tablet, for a named Luding set (``dem_params``).

``python -m campaigns.validation compaction --dem-params calibrated`` (``make validate-compaction
DEM=calibrated``) compacts every Table 5.3 formulation at its Table 5.3 pressure (sum convention)
at the reduced validation scale, and those of :data:`FULL_SCALE` at thesis scale, with the
set's parameters; finished runs with the same parameters are reused.  It writes
``docs/validation/compaction_<set>.csv`` and the section ``compaction_<set>``, which sets the
porosity inside the tablet against the experiment beside the thesis's box reading (whose corners
lie outside the cylinder and count as pore), for this set and - where its runs exist - for the
thesis set of ``make validate-compaction``.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd

import params
from launch.process import run_script
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import finished_with

from .sections import SECTIONS, and_list

REDUCED_SCALE = 0.33
"""Share of Table 5.4's particle counts at the reduced validation scale (3,100-4,000 spheres, die radius 0.57 mm)."""
FULL_SCALE = {"thesis": ("PH101_e15",), "calibrated": ("PH101_e15", "PH101_CCS2", "PH101_CCS8")}
"""Formulations also compacted at thesis scale (10,000-12,000 spheres, 2 YADE threads) per set.  PH101 + 2 % CCS
joined the calibrated set on 2026-12-18, after issue 20's decomposition had named the tablet's size as the next
hypothesis: with it the 8 %/2 % ratio is measured at the thesis's counts (``docs/decisions.md``)."""
CALIBRATION = PROJECT_ROOT / "runs" / "calibration_porosity"
"""The calibration folder whose result the section describes (copied into docs/validation/ when present)."""
WORKDIRS = {
    "thesis": PROJECT_ROOT / "runs" / "validation_compaction",
    "calibrated": PROJECT_ROOT / "runs" / "validation_compaction_calibrated",
}
COLUMNS = [
    "formulation",
    "dem_params",
    "pressure_MPa",
    "experimental_porosity_pct",
    "in_cylinder_porosity_pct",
    "diff_pp",
    "thesis_box_porosity_pct",
    "sphere_volume_porosity_pct",
    "mean_overlap_over_radius",
    "particles",
    "scale",
    "dem_steps",
    "wall_s",
    "git_commit",
]
TARGET_PP = {"reduced": 1.0, "full": 1.5}
"""Issue 17's acceptance: in-tablet porosity within 1.0 point of Table 5.8 at the reduced scale, 1.5 at thesis scale."""


def plan(dem_params: str) -> dict:
    """Run name -> compact.py parameters (without ``out``) of the validation compactions of a set."""
    p = {f"{n}_scale{REDUCED_SCALE}": {"formulation": n, "scale": REDUCED_SCALE} for n in params.load_formulations()}
    p.update({f"{n}_full": {"formulation": n, "scale": 1.0, "threads": 2} for n in FULL_SCALE[dem_params]})
    if dem_params != "thesis":  # the thesis set's runs predate the parameter and keep their (default) parameters
        p = {k: dict(v, dem_params=dem_params) for k, v in p.items()}
    return p


def run_plan(dem_params: str, workdir: Path | None = None, jobs: int = 2, reuse_only: bool = False) -> list[str]:
    """Run the set's missing compactions (the reduced ones ``jobs`` at a time, then thesis scale); returns those
    still missing."""
    workdir = Path(workdir or WORKDIRS[dem_params])
    todo = {k: v for k, v in plan(dem_params).items() if finished_with(workdir / k, v) is None}
    if not reuse_only and todo:

        def one(item):
            name, p = item
            res = run_script("compact.py", dict(p, out=str(workdir / name), overwrite=1), workdir / f"{name}.job")
            if res.returncode != 0:
                print(f"compaction {name} failed (exit {res.returncode}); see {res.stdout_path}", flush=True)

        small = [(k, v) for k, v in todo.items() if v["scale"] < 1]
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            list(pool.map(one, small))
        for item in ((k, v) for k, v in todo.items() if v["scale"] >= 1):  # 2 threads each: one at a time
            one(item)
    return [k for k, v in plan(dem_params).items() if finished_with(workdir / k, v) is None]


def table(dem_params: str, workdir: Path | None = None, record=None) -> pd.DataFrame:
    """One row per finished validation compaction of the set (:data:`COLUMNS`, plus ``run``); a compaction whose
    folder is gone is taken from ``record`` (default: the set's committed table, :class:`campaigns.plans.Record`)."""
    from .plans import Record

    workdir = Path(workdir or WORKDIRS[dem_params])
    record = record or Record(SECTIONS / f"compaction_{dem_params}.csv", ("formulation", "scale"), "dem_steps")
    forms = params.load_formulations()
    rows = []
    for name, p in plan(dem_params).items():
        man = finished_with(workdir / name, p)
        if man is None:
            rows += [
                dict(r, run=name, settled=r.get("settled")) for r in record.get((p["formulation"], float(p["scale"])))
            ]
            continue
        r = dict(man["results"])
        remeasure = workdir / name / "remeasure.json"
        if "porosity_in_cylinder_final" not in r and remeasure.exists():  # a run older than the in-tablet measure
            m = json.loads(remeasure.read_text())
            r.update(
                porosity_voxel_final=m["porosity_voxel"],
                porosity_cylinder_final=m["porosity_cylinder"],
                porosity_in_cylinder_final=m.get("porosity_in_cylinder", math.nan),
            )
        f = forms[p["formulation"]]
        eps_in = r.get("porosity_in_cylinder_final", math.nan)
        rows.append(
            {
                "formulation": p["formulation"],
                "dem_params": man["parameters"].get("dem_params", "thesis"),
                "pressure_MPa": round(f.pressure / 1e6, 1),
                "experimental_porosity_pct": round(100 * f.experimental_porosity, 2),
                "in_cylinder_porosity_pct": round(100 * eps_in, 2),
                "diff_pp": round(100 * (eps_in - f.experimental_porosity), 2),
                "thesis_box_porosity_pct": round(100 * r["porosity_voxel_final"], 2),
                "sphere_volume_porosity_pct": round(100 * r["porosity_cylinder_final"], 2),
                "mean_overlap_over_radius": round(r["mean_overlap_over_radius_final"], 4)
                if r.get("mean_overlap_over_radius_final") is not None
                else math.nan,
                "particles": int(sum(r["particles"].values())),
                "scale": p["scale"],
                "dem_steps": man["dem_steps"],
                "wall_s": round(man["wall_s"], 1),
                "git_commit": man["git_commit"][:12],
                "run": name,
                "settled": r.get("relax_settled"),
            }
        )
    return pd.DataFrame(rows, columns=COLUMNS + ["run", "settled"])


def within_target(df: pd.DataFrame) -> pd.Series:
    """Whether each row meets issue 17's bound (:data:`TARGET_PP`: 1.0 point reduced, 1.5 at thesis scale)."""
    bound = df.scale.map(lambda s: TARGET_PP["full"] if s >= 1 else TARGET_PP["reduced"])
    return df.diff_pp.abs() <= bound


def _luding_text(dem_params: str) -> str:
    dem = params.load_dem()
    if dem_params == "thesis":
        lud = dem.luding
        return (
            f"the thesis's one set for every material: k1 = {lud.k1:g} N/m, kp = {lud.kp:g} N/m, PhiF = "
            f"{lud.phi_f:g}, kc = {lud.kc_over_k1:g} k1 (Tables 5.5/5.7)"
        )
    parts = []
    for m, lud in dem.luding_calibrated.items():
        parts.append(
            f"{m}: k1 = {lud.k1:.4g} N/m, kp = {lud.kp:.4g} N/m (kp/k1 = {lud.kp / lud.k1:.3g}), PhiF = "
            f"{lud.phi_f:.3g}, kc = {lud.kc_over_k1:g} k1"
        )
    src = next(iter(dem.luding_calibrated.values())).sources["k1"] if dem.luding_calibrated else "none"
    return "; ".join(parts) + f" (`params/dem.toml`, `[luding_calibrated.*]`; source: {src})"


def section(dem_params: str, workdir: Path | None = None, missing: list | None = None) -> str:
    """Markdown of the section ``compaction_<set>`` (writes ``docs/validation/compaction_<set>.csv``)."""
    from measures.voxels import voxel_box_corner_fraction

    from .plans import Record
    from .sections import md_table

    record = Record(SECTIONS / f"compaction_{dem_params}.csv", ("formulation", "scale"), "dem_steps")
    df = table(dem_params, workdir, record)
    write_csv(SECTIONS / f"compaction_{dem_params}.csv", df[COLUMNS + ["settled"]])
    thesis = table("thesis") if dem_params != "thesis" else df
    if dem_params != "thesis" and len(thesis):  # the thesis set's in-tablet readings, for the box paragraph
        write_csv(SECTIONS / "compaction_thesis.csv", thesis[COLUMNS + ["settled"]])
    ok = within_target(df)
    shown = df[COLUMNS[:1] + ["scale"] + COLUMNS[2:9] + ["particles", "dem_steps", "wall_s", "settled", "git_commit"]]
    fmt = {
        "in_cylinder_porosity_pct": ".2f",
        "thesis_box_porosity_pct": ".2f",
        "sphere_volume_porosity_pct": ".2f",
        "diff_pp": "+.2f",
        "wall_s": ".0f",
        "mean_overlap_over_radius": ".3f",
        "scale": "g",
    }
    missing = [k for k in (plan(dem_params) if missing is None else missing) if k not in set(df.run)]
    lines = [
        f"## Compaction inside the tablet with the {dem_params} Luding parameters (Table 5.3 / 5.8)",
        "",
        f"Generated by `make validate-compaction DEM={dem_params}` "
        f"(`python -m campaigns.validation compaction --dem-params {dem_params}`): every Table 5.3 formulation at "
        f"its Table 5.3 pressure (sum convention) at {REDUCED_SCALE:g} of Table 5.4's particle counts, and "
        f"{and_list(FULL_SCALE[dem_params])} at thesis scale, default (fast) schedule, seed 1. Luding "
        f"parameters: {_luding_text(dem_params)}. Numbers in `docs/validation/compaction_{dem_params}.csv`.",
        "",
        "`in_cylinder_porosity_pct` is the porosity inside the cylindrical tablet: the thesis's voxel box (the "
        "tablet's extent shrunk by 2 D50, `voxelPorosity` at resolution 200) without the box's corners that lie "
        "outside the cylinder (`yade_scripts/bridge.tablet_porosity`, `porosity_in_cylinder`). It is what a "
        "mass-and-dimensions measurement of a real tablet sees. The thesis's box reading "
        f"(`thesis_box_porosity_pct`) counts those corners as pore: {100 * voxel_box_corner_fraction():.1f} % of the "
        f"box at the thesis's 1 mm radius, {100 * voxel_box_corner_fraction(math.sqrt(REDUCED_SCALE) * 1e-3):.2f} % "
        f"at the reduced {math.sqrt(REDUCED_SCALE):.2f} mm. `mean_overlap_over_radius` is the mean contact overlap "
        "over the reduced radius 2 r1 r2 / (r1 + r2) of the relaxed tablet, the length the Luding law's PhiF is "
        "measured in.",
        "",
        *record.text("compactions"),
        md_table(shown, fmt),
        "",
        (
            f"Not run yet (the command runs them): {', '.join(missing)}."
            if missing
            else "All planned runs are in the table."
        )
        + f" {int(ok.sum())} of {len(df)} rows are within the bound (1.0 point at the reduced scale, 1.5 at thesis "
        "scale).",
    ]
    box = _box_agreement_text(thesis)
    if box:
        lines += ["", box]
    if dem_params == "calibrated":
        lines += ["", calibration_text()]
    return "\n".join(lines) + "\n"


def calibration_text(calibration: Path = CALIBRATION) -> str:
    """How the calibrated set was found, from the calibration's own outputs (copied to docs/validation/ first)."""
    import shutil

    from .sections import md_table

    for src, dst in (
        ("calibration.json", "luding_calibration.json"),
        ("sets.csv", "luding_calibration_sets.csv"),
        ("surface.png", "luding_calibration.png"),
    ):
        if (calibration / src).exists():
            shutil.copyfile(calibration / src, SECTIONS / dst)
    path = SECTIONS / "luding_calibration.json"
    if not path.exists():
        return "The calibration (`python -m campaigns.calibrate porosity`) has not been run yet."
    res = json.loads(path.read_text())
    sets = pd.read_csv(SECTIONS / "luding_calibration_sets.csv")
    best = res["best"]
    forms = [t["formulation"] for t in res["targets"]]
    ref = res.get("reference_scale")
    top = sets[sets.settled.astype(bool)].sort_values(["scale", "sse_pp2"]).groupby("scale").head(4)
    pcols = [c for c in sets.columns if c.startswith("p_")]
    shown = top[["scale"] + pcols + ["rms_pp", "max_abs_pp"] + [f"diff_pp_{f}" for f in forms]].rename(
        columns=lambda c: c.removeprefix("diff_pp_").removeprefix("p_")
    )
    n_unsettled = len(res.get("unsettled_sets", []))
    return "\n".join(
        [
            "### How the calibrated set was found",
            "",
            f'`python -m campaigns.calibrate porosity --space "{res["space"]}"` (commit {res["git_commit"][:12]}; '
            f"{res['runs']} compactions, seed {res['seed']}): objective = {res['objective']}, over "
            f"{', '.join(forms)} together. A full-factorial grid and response-surface refinements (a quadratic "
            f"surface per point, the summed misfit minimised on them) on tablets of {res['scale']:g} of Table 5.4's "
            "counts"
            + (
                f"; then the best set was compacted at {ref:g}, the per-point difference between the two scales "
                f"({', '.join(f'{k} {v:+.2f}' for k, v in (res.get('scale_offset_pp') or {}).items())} points) added "
                "to the surfaces, and the search continued"
                if ref
                else ""
            )
            + ". The search box (`--space`) was chosen after probes outside these data, in which PhiF = 0.1 and "
            "0.15 gave tablets that sprang apart or had not settled (`docs/decisions.md`, calibrated Luding "
            "parameters)"
            + f". {n_unsettled} set(s) gave tablets that had not settled after ejection within the step cap and were "
            f"left out. Best set at scale {best['scale']:g}: "
            f"{', '.join(f'{k} = {v:.4g}' for k, v in best['values'].items())}: rms {best['rms_pp']:.2f} points, "
            f"largest {best['max_abs_pp']:.2f} points. The best few sets per scale (misfit per point in percentage "
            "points, simulated minus experimental; every set in `docs/validation/luding_calibration_sets.csv`):",
            "",
            md_table(
                shown,
                {
                    "rms_pp": ".2f",
                    "max_abs_pp": ".2f",
                    **{f: "+.2f" for f in forms},
                    "scale": "g",
                    "k1": ".4g",
                    "phi_f": ".3g",
                    "kp_over_k1": ".3g",
                },
            ),
            "",
            _noise_text(best, forms, table("calibrated")),
            "",
            "![calibration surface](validation/luding_calibration.png)",
        ]
    )


def _noise_text(best: dict, forms: list, df: pd.DataFrame) -> str:
    """The validation runs (``df``: values as written in params/dem.toml) beside the calibration's runs of the exact
    best set."""
    red = df[(df.scale == best["scale"])].set_index("formulation")
    if red.empty or best["scale"] != REDUCED_SCALE:
        return ""
    d = [abs(red.loc[f, "diff_pp"] - best["diff_pp"][f]) for f in forms if f in red.index]
    return (
        "The validation runs above use the values as written in `params/dem.toml` (rounded to 6 significant digits); "
        f"against the calibration's own {best['scale']:g}-scale runs of the unrounded set their porosities differ by "
        f"{min(d):.2f}-{max(d):.2f} points (same seed, same fill): a relative change of 1e-6 in the parameters "
        "rearranges the packing. That is the noise of one compaction at this scale, and the resolution of the fit."
    )


def _box_agreement_text(thesis: pd.DataFrame) -> str:
    """Where the thesis's apparent agreement at thesis scale came from, in the thesis set's own numbers."""
    full = thesis[(thesis.scale >= 1) & (thesis.formulation == "PH101_e15")]
    if full.empty:
        return ""
    r = full.iloc[0]
    return (
        "**The thesis's apparent agreement came from the box corners.** With the thesis's parameters, PH101 15 % at "
        f"thesis scale reads {r.thesis_box_porosity_pct:.2f} % in the thesis's box against the experiment's "
        f"{r.experimental_porosity_pct:.1f} %, but {r.in_cylinder_porosity_pct:.2f} % inside the tablet "
        f"({r.diff_pp:+.2f} points): the box's corners outside the cylinder made up "
        f"{r.thesis_box_porosity_pct - r.in_cylinder_porosity_pct:.2f} points of the reading."
    )
