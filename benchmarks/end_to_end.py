"""Benchmark: one thesis-scale formulation from loose fill to a confirmed swelling maximum, today's
numerics (``baseline``, frozen here) against the current defaults (``default``), side by side.

``make bench-end-to-end`` runs, for each ``--formulation`` (PH101 + 5 % CCS and PH101 15 % by
default), at thesis scale (Table 5.4's particle counts), seed 1, on ``--threads`` YADE threads, one
after the other:

1. ``<form>/baseline/compact`` and ``<form>/default/compact``: compaction of the same loose fill
   (same counts and seed) with the baseline's and the default's compaction numerics;
2. ``<form>/baseline/disintegrate`` and ``<form>/default/disintegrate``: each on its own compact,
   chapter-6 model front, to the stop rule (``stop = "max"``): the end-to-end cost;
3. ``<form>/default/on_baseline_compact``: the default's disintegration on the *baseline* compact,
   for the accuracy figures against the baseline on the same compact (not run while the default
   disintegration numerics are the baseline's: it would repeat ``baseline/disintegrate`` exactly, so the
   curve figures are zero by construction and only the compacts' porosity is compared)

and ``reduced/compact``, ``reduced/disintegrate``: the current defaults on a tablet of 0.33 of the counts (the
die area scales; fill height and thickness stay), the smaller target ``docs/decisions.md`` names as the other way
to the 20 minutes, its swelling curve measured against the thesis-scale ``default`` on ``T*``

(the baseline's disintegration, by far the longest stage, runs last; ``--stages`` runs only the stages named),
and writes ``docs/validation/end_to_end.csv`` (one row per stage: DEM steps and wall time in all
and to ``t_max``, peak memory, ``t_max``, ``T*_max``, the compact's porosity inside the tablet,
commit, date, the 1-minute load average when it finished) and a generated section with the ratios
and the accuracy figures of issue 19 (normalised front-face and thickness swelling within 2 % RMSE
of their maximum, ``T*_max`` within 2 %, porosity within 0.3 points).

While the current defaults equal the baseline, the ``default`` stages would repeat the baseline's
runs; they are skipped and the section says so.  A benchmark, not a test: about 75 minutes per
formulation and variant at today's speed.  Every stage is a run folder: a finished one with the same
parameters is reused, an interrupted stage resumes from its checkpoint (a compaction's wall time then
sums its segments), so the bench can be stopped and started again across sessions.  Runs
missing at the time of writing are listed in the section as pending.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
from pathlib import Path

import pandas as pd

from campaigns.sections import SECTIONS, md_table, write_section
from compaction.config import DEFAULTS as COMPACTION_DEFAULTS
from compaction.config import PREDATES as COMPACTION_PREDATES
from disintegration.config import DEFAULTS as DISINTEGRATION_DEFAULTS
from launch.process import interrupt_on_signals, run_script
from measures.curves import normalised_swelling, rmse_on_grid
from runfolder.checkpoint import latest_checkpoint
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import finished_with, load_manifest

FORMULATIONS = ("PH101_e15", "PH101_CCS5")
"""Run order: PH101 15 % first, whose pair (baseline and default) fits in a 3-hour session on the 2 cores here;
PH101 + 5 % CCS's baseline disintegration alone was 5.2 h to t = 9.7 s of about 30 s (its fast-swelling CCS
particles bound the macro step)."""
WORKDIR = PROJECT_ROOT / "runs" / "bench_end_to_end"
PROFILES_CSV = SECTIONS / "end_to_end_profiles.csv"
"""The profile of every disintegration stage (formulation, stage, profile, load_1min, finished): of a finished one
from its manifest, of an unfinished one as last written; kept for a stage whose run folder is gone."""

ACCURACY_CSV = SECTIONS / "end_to_end_accuracy.csv"
"""The accuracy comparisons (:func:`accuracy`, :func:`scale_accuracy`; one row per formulation and ``comparison``),
kept for a formulation whose run folders are gone."""

ACCURACY_COLUMNS = [
    "formulation",
    "comparison",
    "rmse_swelling_m",
    "rmse_thickness_swelling_m",
    "t_star_max_rel",
    "t_star_max_thickness_rel",
    "porosity_pp",
    "released_pct_reference",
    "released_pct_candidate",
]


def accuracy_rows(acc: list, scale_acc: list) -> pd.DataFrame:
    """The comparisons as a tidy table (:data:`ACCURACY_COLUMNS`): ``default_vs_baseline`` and
    ``reduced_vs_thesis_scale``."""
    rows = [dict(a, comparison="default_vs_baseline") for a in acc]
    for a in scale_acc:
        ref, cand = a["released_pct"]
        rows.append(
            dict(
                {k: v for k, v in a.items() if k != "released_pct"},
                comparison="reduced_vs_thesis_scale",
                released_pct_reference=ref,
                released_pct_candidate=cand,
            )
        )
    return pd.DataFrame(rows, columns=ACCURACY_COLUMNS)


def recorded_accuracy(table: pd.DataFrame, formulation: str, comparison: str) -> dict | None:
    """A comparison of the committed table (:func:`accuracy_rows`) in the form :func:`accuracy` /
    :func:`scale_accuracy` return it, or None."""
    if not len(table):
        return None
    hit = table[(table["formulation"] == formulation) & (table["comparison"] == comparison)]
    if not len(hit):
        return None
    row = {k: v for k, v in hit.iloc[-1].to_dict().items() if k != "comparison" and not _missing(v)}
    if comparison == "reduced_vs_thesis_scale":
        row["released_pct"] = (row.pop("released_pct_reference"), row.pop("released_pct_candidate"))
    return row


def _missing(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


BASELINE = {
    "compaction": {
        "schedule": "fast",
        "density_scale": None,
        "equal_time_scales": None,
        "load_speed": None,
        "unload_speed": None,
        "approach_speed": 0.2,
        "dt": None,
        "dt_safety": 0.3,
        "damping": None,
        "fill_solid_fraction": 0.3,
        "relax_tol": 0.01,
        "relax_max_steps": 200000,
        "relax_damping": 0.5,
        "relax_ke_fraction": 0.001,
        "check_every": 50,
        "record_every": 500,
        "curve_voxel_resolution": 60,
        "max_inertial_number": 0.01,
        "load_inertial_number": 0.008,
        "approach_solid_fraction": 0.5,
        "touch_pressure_fraction": 0.005,
        "unload_force_fraction": 0.001,
        "unload_clearance": "all",
    },
    "disintegration": {
        "scheme": "quasistatic",
        "radius_step": 0.01,
        "radius_step_minor": 0.04,
        "front_step_d50": 0.25,
        "dt_max": 0.1,
        "dt_min": 0.00025,
        "growth_steps": 0,
        "growth_chunk": 25,
        "relax_tol": 0.04,
        "relax_min_steps": 20,
        "relax_max_steps": 5000,
        "relax_chunk": 25,
        "relax_damping": 0.5,
        "relax_force_floor": 0.1,
        "relax_mass": "scaled",
        "dt_safety": 0.45,
        "stop_hold": 0.5,
        "stop_min_hold": None,
        "stop_rel_tol": 0.01,
        "stop_measure": "front_face",
        "fw_policy": "initial",
        "voxel_resolution": 100,
        "porosity_every": 1,
        "snapshot_interval": 2.0,
        "checkpoint_every": 50,
        "vtk": True,
    },
}
"""The numerics of issue 19's starting point (the defaults at commit 9329999), frozen: the baseline
stays what it was when the defaults change."""

REDUCED = "reduced"
REDUCED_SCALE = 0.33
"""The validation's reduced scale (``campaigns.validation.compaction_runs.COMPACTION_REDUCED_SCALE``): 0.33 of
Table 5.4's counts, die radius 0.57 mm, the same fill height and tablet thickness."""

TARGET_TOTAL_S = 20 * 60
TARGET_COMPACTION_S = 5 * 60
ACCURACY = {"swelling_rmse": 0.02, "t_star_max_rel": 0.02, "porosity_pp": 0.3}


def variant_parameters(variant: str, stage: str) -> dict:
    """The parameters a variant gives explicitly: the frozen baseline, or the current defaults."""
    if variant == "baseline":
        return dict(BASELINE[stage])
    defaults = COMPACTION_DEFAULTS if stage == "compaction" else DISINTEGRATION_DEFAULTS
    return {k: defaults[k] for k in BASELINE[stage]}


def default_equals_baseline() -> bool:
    return all(variant_parameters("default", s) == BASELINE[s] for s in BASELINE)


def same_disintegration_numerics() -> bool:
    """Whether the default disintegration is the baseline's: then the default's run on the baseline compact would
    repeat ``baseline/disintegrate`` exactly (hours), and that run stands in for it."""
    return variant_parameters("default", "disintegration") == BASELINE["disintegration"]


def _finished(out: Path, params: dict) -> dict | None:
    """The manifest of a finished stage made with ``params`` (``None`` values - rules the config resolves,
    recorded resolved - are not compared)."""
    want = {k: v for k, v in params.items() if v is not None}
    have = load_manifest(out).get("parameters") or {}
    for key, before in COMPACTION_PREDATES.items():  # a run older than the parameter ran with its earlier rule
        if key in want and key not in have and want[key] == before:
            del want[key]
    return finished_with(out, want)


def run_stage(script: str, params: dict, out: Path, threads: int, resumable: bool) -> dict:
    """Run (or reuse, or resume) one stage; its manifest (the speed scan runs its candidates through it too)."""
    man = _finished(out, params)
    if man is not None:
        return man
    if (out / "manifest.json").exists():  # finished with other parameters: run again
        shutil.rmtree(out)
    p = dict(params, out=str(out))
    if resumable and latest_checkpoint(out) is not None:
        p["resume"] = True
    elif out.exists():
        shutil.rmtree(out)
    print(f"[bench] running {out.relative_to(PROJECT_ROOT) if out.is_relative_to(PROJECT_ROOT) else out}", flush=True)
    res = run_script(script, p, out.parent / f"{out.name}.job", threads=threads)
    if res.returncode != 0:
        raise RuntimeError(f"{out} failed (exit {res.returncode}); see {res.stdout_path}")
    return load_manifest(out, required=True)


def stages(formulation: str, workdir: Path, threads: int, variants) -> list[tuple]:
    """(name, script, parameters, folder, resumable) of every stage, in the order they run.

    Besides the two variants, ``reduced`` is the current defaults on a tablet of ``REDUCED_SCALE`` of the
    counts (same seed, fill height and thickness: the die area scales), the smaller target that
    ``docs/decisions.md`` names as the alternative to fewer steps; its accuracy is measured against ``default``
    at thesis scale.
    """
    out = []
    base = workdir / formulation
    scales = {v: 1.0 for v in variants} | {REDUCED: REDUCED_SCALE}
    numerics = {v: v for v in variants} | {REDUCED: variants[-1]}  # the defaults (the baseline while they equal it)
    for v in scales:
        comp = dict(
            variant_parameters(numerics[v], "compaction"),
            formulation=formulation,
            scale=scales[v],
            seed=1,
            threads=threads,
        )
        out.append((f"{v}/compact", "compact.py", comp, base / v / "compact", True))
    for v in scales:
        dis = dict(
            variant_parameters(numerics[v], "disintegration"),
            state=str(base / v / "compact"),
            liquid_mode="model",
            stop="max",
            threads=threads,
        )
        out.append((f"{v}/disintegrate", "disintegrate.py", dis, base / v / "disintegrate", True))
    if "default" in variants and "baseline" in variants and not same_disintegration_numerics():
        dis = dict(
            variant_parameters("default", "disintegration"),
            state=str(base / "baseline" / "compact"),
            liquid_mode="model",
            stop="max",
            threads=threads,
        )
        out.append(
            ("default/on_baseline_compact", "disintegrate.py", dis, base / "default" / "on_baseline_compact", True)
        )
    # the baseline's disintegration is by far the longest stage (hours): it runs last
    return sorted(out, key=lambda st: st[0] == "baseline/disintegrate")


def _at_t_max(run: Path, t_max: float) -> tuple[float, float]:
    """DEM steps and wall time [s] of the first time-series row at or after ``t_max``."""
    ts = pd.read_csv(run / "timeseries.csv")
    row = ts[ts["time_s"] >= t_max - 1e-12].iloc[0]
    return float(row["dem_steps"]), float(row["wall_s"])


def stage_row(formulation: str, name: str, folder: Path) -> dict:
    man = load_manifest(folder, required=True)
    r = man["results"]
    row = {
        "formulation": formulation,
        "stage": name,
        "dem_steps": man["dem_steps"],
        "wall_s": round(man["wall_s"], 1),
        "git_commit": man["git_commit"][:12],
        "measured_utc": str(man.get("created_utc", ""))[:16],
        "threads": int(man["parameters"].get("threads", 1)),  # wall times compare only at equal threads and load
    }
    if man["kind"] == "compaction":
        row.update(
            particles=int(sum(r["particles"].values())),
            porosity_in_cylinder_pct=round(100 * r["porosity_in_cylinder_final"], 3),
            peak_rss_mb=round(r["peak_rss_mb"]) if "peak_rss_mb" in r else None,
        )
    else:
        steps_max, wall_max = _at_t_max(folder, r["t_max_s"])
        row.update(
            particles=int(sum(r["particles"].values())),
            t_max_s=round(r["t_max_s"], 4),
            t_star_max=round(r["t_star_max"], 5),
            dem_steps_to_t_max=int(steps_max),
            wall_to_t_max_s=round(wall_max, 1),
            peak_rss_mb=round(r["peak_rss_mb"]),
            stop_reason=r["stop_reason"],
        )
    return row


def accuracy(workdir: Path, formulation: str) -> dict | None:
    """Default against baseline on the same (baseline) compact; porosity of the two compacts."""
    base, cand = workdir / formulation / "baseline", workdir / formulation / "default"
    on_base = base / "disintegrate" if same_disintegration_numerics() else cand / "on_baseline_compact"
    if not all((d / "manifest.json").exists() for d in (base / "disintegrate", on_base, cand / "compact")):
        return None
    a, b = (
        pd.read_csv(base / "disintegrate" / "timeseries.csv"),
        pd.read_csv(on_base / "timeseries.csv"),
    )
    out = {"formulation": formulation}
    for col in ("swelling_m", "thickness_swelling_m"):
        out[f"rmse_{col}"] = float(
            rmse_on_grid(a["time_s"], normalised_swelling(a[col]), b["time_s"], normalised_swelling(b[col]))
        )
    ra = load_manifest(base / "disintegrate")["results"]
    rb = load_manifest(on_base)["results"]
    out["t_star_max_rel"] = rb["t_star_max"] / ra["t_star_max"] - 1.0
    pa = load_manifest(base / "compact")["results"]["porosity_in_cylinder_final"]
    pb = load_manifest(cand / "compact")["results"]["porosity_in_cylinder_final"]
    out["porosity_pp"] = 100 * (pb - pa)
    return out


def scale_accuracy(workdir: Path, formulation: str, reference: str = "default") -> dict | None:
    """The reduced tablet against the thesis-scale one (``reference``: the variant whose numerics it shares), the
    normalised front-face and thickness swelling compared on ``T*`` (the two tablets' ``H0`` differ a little),
    ``T*_max`` and the compacts' porosity inside the tablet."""
    full, small = workdir / formulation / reference, workdir / formulation / REDUCED
    if not all((d / "manifest.json").exists() for d in (full / "disintegrate", small / "disintegrate")):
        return None
    a, b = pd.read_csv(full / "disintegrate" / "timeseries.csv"), pd.read_csv(small / "disintegrate" / "timeseries.csv")
    out = {"formulation": formulation}
    for col in ("swelling_m", "thickness_swelling_m"):
        out[f"rmse_{col}"] = float(
            rmse_on_grid(a["t_star"], normalised_swelling(a[col]), b["t_star"], normalised_swelling(b[col]))
        )
    ra, rb = (load_manifest(d / "disintegrate")["results"] for d in (full, small))
    out["t_star_max_rel"] = rb["t_star_max"] / ra["t_star_max"] - 1.0
    out["t_star_max_thickness_rel"] = rb["t_star_max_thickness"] / ra["t_star_max_thickness"] - 1.0
    pa, pb = (load_manifest(d / "compact")["results"]["porosity_in_cylinder_final"] for d in (full, small))
    out["porosity_pp"] = 100 * (pb - pa)
    out["released_pct"] = (100 * ra["released_fraction_final"], 100 * rb["released_fraction_final"])
    return out


def scale_accuracy_text(a: dict) -> str:
    ok = (
        a["rmse_swelling_m"] <= ACCURACY["swelling_rmse"]
        and a["rmse_thickness_swelling_m"] <= ACCURACY["swelling_rmse"]
        and abs(a["t_star_max_rel"]) <= ACCURACY["t_star_max_rel"]
        and abs(a["porosity_pp"]) <= ACCURACY["porosity_pp"]
    )
    return (
        f"{a['formulation']}, the reduced tablet ({REDUCED_SCALE:g} of the counts) against thesis scale, both on the "
        f"defaults: normalised front-face swelling {100 * a['rmse_swelling_m']:.2f} % RMSE on T*, thickness "
        f"{100 * a['rmse_thickness_swelling_m']:.2f} %, T*_max {100 * a['t_star_max_rel']:+.2f} % (thickness maximum "
        f"{100 * a['t_star_max_thickness_rel']:+.2f} %), compact porosity {a['porosity_pp']:+.2f} points, released "
        f"{a['released_pct'][1]:.2f} % against {a['released_pct'][0]:.2f} %: "
        + ("within issue 19's accuracy figures" if ok else "NOT within issue 19's accuracy figures")
        + f" (2 % RMSE, T*_max 2 %, porosity {ACCURACY['porosity_pp']} points)."
    )


PHASES = (
    "read",
    "swelling",
    "radii",
    "measure",
    "cells",
    "voxels",
    "fw",
    "snapshot",
    "timeseries",
    "checkpoint",
    "predictor",
)


def profile(counters: dict, wall_s: float) -> str:
    """Where a disintegration's wall time went: DEM steps and the driver's phases (``wall_by_phase_s``)."""
    dem = counters.get("dem_wall_s", 0.0)
    parts = [f"DEM {dem:.0f} s ({100 * dem / wall_s:.0f} %)"]
    for ph in PHASES:
        v = counters.get(f"wall_{ph}_s", counters.get(ph))
        if v:
            parts.append(f"{ph} {v:.1f} s")
    steps = counters.get("dem_steps")
    rate = f", {steps / dem:.1f} DEM steps per DEM second" if steps and dem else ""
    return f"{wall_s:.0f} s wall: " + ", ".join(parts) + f" (measure includes cells and voxels){rate}"


def pending_profile(folder: Path) -> str | None:
    """The profile of an unfinished disintegration so far, from its newest checkpoint."""
    ck = latest_checkpoint(folder)
    if ck is None:
        return None
    meta = json.loads((ck / "driver.json").read_text())
    c = meta["counters"]
    t = float(meta["front"]["time"])
    return f"at update {c['update']} (t = {t:.3g} s, {c['dem_steps']} DEM steps): " + profile(c, c["wall_before"])


def budget_text(rows: pd.DataFrame) -> list[str]:
    """Per formulation and variant with both stages measured: what the 20-minute target leaves the disintegration
    after the compaction, in DEM steps at the disintegration's own measured rate, against the DEM steps it took."""
    out = []
    for (form, variant), g in rows.assign(variant=rows["stage"].str.split("/").str[0]).groupby(
        ["formulation", "variant"], sort=False
    ):
        by = g.set_index("stage")
        comp, dis = f"{variant}/compact", f"{variant}/disintegrate"
        if comp not in by.index or dis not in by.index:
            continue
        rate = float(by.at[dis, "dem_steps"]) / float(by.at[dis, "wall_s"])
        left = TARGET_TOTAL_S - float(by.at[comp, "wall_s"])
        steps = float(by.at[dis, "dem_steps"])
        if left <= 0:
            out.append(f"- {form}, {variant}: the compaction alone took longer than the {TARGET_TOTAL_S} s target.")
            continue
        out.append(
            f"- {form}, {variant}: at the disintegration's measured {rate:.1f} DEM steps per second of wall, the "
            f"{TARGET_TOTAL_S // 60}-minute target leaves it {left:.0f} s after the compaction, {left * rate:,.0f} DEM "
            f"steps, against the {steps:,.0f} it took: "
            + (
                "met."
                if steps <= left * rate
                else f"{steps / (left * rate):.1f}x fewer (or that much cheaper) steps needed."
            )
        )
    return out


def other_formulations(previous: pd.DataFrame, forms) -> tuple[list, list]:
    """The committed rows of formulations outside this run's plan (``--formulation`` names fewer), kept as they
    are, and the note that says so: a bench of one formulation does not drop the other's measurements."""
    others = previous[~previous["formulation"].isin(forms)] if len(previous) else pd.DataFrame()
    if not len(others):
        return [], []
    names = ", ".join(sorted(others["formulation"].unique()))
    return others.to_dict("records"), [f"Not run this time, rows kept from the committed table: {names}."]


def section(rows: pd.DataFrame, acc: list, pending: list, skipped_default: bool, notes=(), scale_acc=()) -> str:
    lines = [
        "## End to end: loose fill to a confirmed swelling maximum at thesis scale (benchmark)",
        "",
        "Generated by `make bench-end-to-end` (`python -m benchmarks.end_to_end`): each formulation at thesis scale "
        "(Table 5.4's counts, seed 1), compaction then the chapter-6 model front to the stop rule, on 2 YADE threads, "
        "one stage after another; `baseline` is the numerics of issue 19's start (frozen in the bench), `default` the "
        "current defaults, `reduced` the current defaults on a tablet of "
        f"{REDUCED_SCALE:g} of the counts (the die area scales; fill height and thickness stay), the smaller target "
        "that `docs/decisions.md` names as the other way to the 20 minutes. Numbers in "
        "`docs/validation/end_to_end.csv`; `load_1min` is the load average when a stage "
        "ended (about 2 is the stage's own two threads; it does not show what ran beside a stage earlier, which "
        f"`docs/decisions.md` says where it happened). Targets: {TARGET_TOTAL_S // 60} min in all, "
        f"compaction {TARGET_COMPACTION_S // 60} min.",
        "",
    ]
    if skipped_default:
        lines += ["The current defaults are still the baseline's, so the `default` stages are not run.", ""]
    if len(rows):
        lines += [md_table(rows), ""]
        totals = rows[rows["stage"].str.endswith(("/compact", "/disintegrate"))].copy()
        totals["variant"] = totals["stage"].str.split("/").str[0]
        for (form, variant), g in totals.groupby(["formulation", "variant"]):
            if len(g) == 2:
                wall = float(g["wall_s"].sum())
                lines.append(f"- {form}, {variant}: {wall / 60:.1f} min in all ({wall:.0f} s).")
        comp = rows[rows["stage"].str.endswith("/compact")].set_index(["formulation", "stage"])
        for form in rows["formulation"].unique():
            b, d = (form, "baseline/compact"), (form, "default/compact")
            if b in comp.index and d in comp.index:
                wall = float(comp.at[d, "wall_s"])
                dpor = comp.at[d, "porosity_in_cylinder_pct"] - comp.at[b, "porosity_in_cylinder_pct"]
                if comp.at[b, "threads"] != comp.at[d, "threads"]:
                    lines.append(
                        f"- {form}, compaction: the two ran on {comp.at[b, 'threads']} and {comp.at[d, 'threads']} "
                        "threads (see load_1min): compare their DEM steps, not their wall times"
                    )
                lines.append(
                    f"- {form}, compaction: default {comp.at[b, 'dem_steps'] / comp.at[d, 'dem_steps']:.2f}x fewer DEM "
                    f"steps and {comp.at[b, 'wall_s'] / wall:.2f}x less wall time than the baseline, porosity inside "
                    f"the tablet {dpor:+.2f} "
                    f"points; {wall:.0f} s against the {TARGET_COMPACTION_S} s target: "
                    + ("met" if wall <= TARGET_COMPACTION_S else f"NOT met (by {wall - TARGET_COMPACTION_S:.0f} s)")
                )
        lines.append("")
        lines += budget_text(rows)
    for a in acc:
        lines.append(
            f"- {a['formulation']}, default on the baseline compact: normalised front-face swelling "
            f"{100 * a['rmse_swelling_m']:.2f} % RMSE, thickness {100 * a['rmse_thickness_swelling_m']:.2f} %, "
            f"T*_max {100 * a['t_star_max_rel']:+.2f} %, compact porosity {a['porosity_pp']:+.2f} points."
        )
    for a in scale_acc:
        lines.append("- " + scale_accuracy_text(a))
    for note in notes:
        lines.append(f"- {note}")
    if pending:
        lines += [
            "Pending (not finished when this section was written; `make bench-end-to-end` resumes them): "
            + ", ".join(f"`{p}`" for p in pending)
            + ".",
        ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(prog="python -m benchmarks.end_to_end", description=__doc__.split("\n\n")[0])
    ap.add_argument("--formulation", action="append", help=f"repeatable; default {', '.join(FORMULATIONS)}")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--workdir", type=Path, default=WORKDIR)
    ap.add_argument(
        "--report-only", action="store_true", help="write the section from the finished stages, run nothing"
    )
    ap.add_argument(
        "--stages",
        nargs="+",
        default=None,
        help="run only these stages (e.g. default/compact default/disintegrate); the others are reported as they are",
    )
    args = ap.parse_args(argv)
    forms = args.formulation or list(FORMULATIONS)
    reported = list(dict.fromkeys([*FORMULATIONS, *forms]))  # the section reports all; ``forms`` are run
    skipped_default = default_equals_baseline()
    variants = ("baseline",) if skipped_default else ("baseline", "default")
    previous = pd.read_csv(SECTIONS / "end_to_end.csv") if (SECTIONS / "end_to_end.csv").exists() else pd.DataFrame()
    plan = [(form, *stage) for form in reported for stage in stages(form, args.workdir, args.threads, variants)]

    def load_when_run(form, name):
        same = previous[(previous["formulation"] == form) & (previous["stage"] == name)] if len(previous) else []
        return float(same["load_1min"].iloc[-1]) if len(same) else math.nan  # as measured when it ran

    profiles = pd.read_csv(PROFILES_CSV) if PROFILES_CSV.exists() else pd.DataFrame()
    if len(profiles) and "finished" not in profiles:  # a table of only unfinished stages' profiles
        profiles["finished"] = False
    recorded_acc = pd.read_csv(ACCURACY_CSV) if ACCURACY_CSV.exists() else pd.DataFrame()

    def recorded_profiles(form, name, finished):
        if not len(profiles):
            return []
        hit = profiles[(profiles["formulation"] == form) & (profiles["stage"] == name)]
        return hit[hit["finished"].astype(bool) == finished].to_dict("records")

    def publish(measured: dict):
        """The CSV and the section from every finished stage (after each stage, so a stopped bench keeps them)."""
        rows, pending, notes, profile_rows, kept_stages = [], [], [], [], []
        for form, name, script, p, folder, _ in plan:
            if _finished(folder, p) is None:
                kept = (
                    previous[(previous["formulation"] == form) & (previous["stage"] == name)] if len(previous) else []
                )
                if len(kept):  # measured before on a machine whose run folders are gone: the committed row stands
                    rows.append(kept.iloc[-1].to_dict())
                    kept_stages.append(f"{form}/{name}")
                    for r in recorded_profiles(form, name, True):
                        profile_rows.append(r)
                        notes.append(f"{form}, {name}: profile {r['profile']} (kept from the committed table).")
                    continue
                pending.append(f"{form}/{name}")
                so_far = pending_profile(folder) if script == "disintegrate.py" else None
                if so_far:
                    load = round(os.getloadavg()[0], 2)
                    mine = [{"formulation": form, "stage": name, "profile": so_far, "load_1min": load}]
                    mine[0]["finished"] = False
                else:  # its folder is gone: the profile as last written
                    mine = recorded_profiles(form, name, False)
                profile_rows += mine
                notes += [
                    f"{form}, {name} (pending), profile {r['profile']} (1-minute load {r['load_1min']:.2f} "
                    "when written)."
                    for r in mine
                ]
                continue
            if script == "disintegrate.py":
                man = load_manifest(folder, required=True)
                c = {
                    "dem_wall_s": man["results"]["dem_wall_s"],
                    "dem_steps": man["dem_steps"],
                    **man["results"].get("wall_by_phase_s", {}),
                }
                notes.append(f"{form}, {name}: profile " + profile(c, man["wall_s"]) + ".")
            row = stage_row(form, name, folder)
            row["load_1min"] = measured.get((form, name), load_when_run(form, name))
            rows.append(row)
            if script == "disintegrate.py":
                profile_rows.append(
                    {
                        "formulation": form,
                        "stage": name,
                        "profile": profile(c, man["wall_s"]),
                        "load_1min": row["load_1min"],
                        "finished": True,
                    }
                )
        if kept_stages:
            notes.insert(
                0,
                "Kept from the committed table, their run folders not being on this machine (`runs/` is not in "
                "git): " + ", ".join(f"`{k}`" for k in kept_stages) + ".",
            )
        acc = [
            a
            for f in reported
            if (a := accuracy(args.workdir, f) or recorded_accuracy(recorded_acc, f, "default_vs_baseline"))
        ]
        scale_acc = [
            a
            for f in reported
            if (
                a := scale_accuracy(args.workdir, f, variants[-1])
                or recorded_accuracy(recorded_acc, f, "reduced_vs_thesis_scale")
            )
        ]
        if acc or scale_acc:
            write_csv(ACCURACY_CSV, accuracy_rows(acc, scale_acc))
        kept, note = other_formulations(previous, reported)
        rows = kept + rows
        notes += note
        table = pd.DataFrame(rows)
        if len(table):
            write_csv(SECTIONS / "end_to_end.csv", table)
        if profile_rows:
            write_csv(PROFILES_CSV, pd.DataFrame(profile_rows))
        text = section(table, acc, pending, skipped_default, notes, scale_acc)
        print(f"wrote {write_section('end_to_end', text)}", flush=True)

    measured = {}
    for form, name, script, p, folder, resumable in plan:
        if args.report_only:
            break
        if form not in forms or (args.stages is not None and name not in args.stages):
            continue
        run_stage(script, p, folder, args.threads, resumable)
        measured[(form, name)] = round(os.getloadavg()[0], 2)
        publish(measured)
    publish(measured)
    return 0


if __name__ == "__main__":
    sys.exit(main())
