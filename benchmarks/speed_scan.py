"""Benchmark: which quasi-static numerics reach the same swelling curve in fewer DEM steps (issue 19)?

``make bench-speed-scan`` compacts one PH101 + 5 % CCS tablet at ``--scale`` of the thesis's
particle count (0.1: about 1,150 spheres; the die area scales, the 1 mm fill height and so the
tablet's thickness and the front's transit time stay the thesis's) with the frozen baseline
compaction of :mod:`benchmarks.end_to_end`, then swells it with the chapter-6 model front to the
stop rule (``stop = "max"``) under each candidate of :data:`CANDIDATES`, two YADE processes at a
time on one thread each.  ``baseline`` is the numerics of issue 19's start
(:data:`benchmarks.end_to_end.BASELINE`); every candidate is the baseline with the overrides given.

It prints and writes ``docs/validation/speed_scan.csv``: updates, DEM steps in all and to the
front-face maximum, wall time, ``t_max`` and ``T*_max`` of the front face and of the two-face
thickness, their change against the baseline, and the RMSE of the normalised front-face and
thickness curves against the baseline's (``measures.curves.rmse_on_grid`` on their common span,
each curve divided by its own maximum) - the accuracy figures of issue 19.  Wall times of runs made
two at a time are comparable with each other, not with a quiet machine; DEM steps are.

Finished runs with the same parameters are reused; an interrupted one resumes from its checkpoint.
A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd

from benchmarks.end_to_end import BASELINE, run_stage
from campaigns.plans import Record
from campaigns.sections import md_table, write_section
from launch.process import interrupt_on_signals
from measures.curves import normalised_swelling, rmse_on_grid, swelling_maximum
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import load_manifest

FORMULATION = "PH101_CCS5"
CSV = PROJECT_ROOT / "docs" / "validation" / "speed_scan.csv"
CHECKS_CSV = PROJECT_ROOT / "docs" / "validation" / "speed_scan_checks.csv"

CANDIDATES = {
    "baseline": {},
    # the same updates, the radii grown over 100 DEM steps inside each (continuation)
    "grow100": {"growth_steps": 100},
    # continuation with bounds four times the baseline's
    "grow100_x4": {"growth_steps": 100, "radius_step": 0.04, "radius_step_minor": 0.16},
    # jumps with bounds four times the baseline's (what continuation is measured against)
    "jump_x4": {"radius_step": 0.04, "radius_step_minor": 0.16},
    # the longest macro step 1 s instead of 0.1 s (acts once the front is through)
    "dt_max1": {"dt_max": 1.0},
    # a looser relaxation tolerance
    "tol008": {"relax_tol": 0.08},
    # the convergence check of jump_x4: every macro-step bound halved, and the tolerance halved
    "jump_x4_half_step": {
        "radius_step": 0.02,
        "radius_step_minor": 0.08,
        "front_step_d50": 0.125,
        "dt_max": 0.05,
        "dt_min": 1.25e-4,
    },
    "jump_x4_half_tol": {"radius_step": 0.04, "radius_step_minor": 0.16, "relax_tol": 0.02},
    # jump_x4 with each update's growth split in two increments 25 DEM steps apart (do fewer particles fly off?)
    "jump_x4_grow50": {"radius_step": 0.04, "radius_step_minor": 0.16, "growth_steps": 50},
    # jumps with bounds eight times the baseline's
    "jump_x8": {"radius_step": 0.08, "radius_step_minor": 0.32},
    # jumps with bounds four times the baseline's and the looser tolerance
    "jump_x4_tol008": {"radius_step": 0.04, "radius_step_minor": 0.16, "relax_tol": 0.08},
    # ... its convergence check: every macro-step bound halved (its half-tolerance check is jump_x4)
    "jump_x4_tol008_half_step": {
        "radius_step": 0.02,
        "radius_step_minor": 0.08,
        "front_step_d50": 0.125,
        "dt_max": 0.05,
        "dt_min": 1.25e-4,
        "relax_tol": 0.08,
    },
    # the relaxation's linear predictor (disintegration.predictor): one sparse solve of the contact network
    # before each relaxation (probe on the 0.02-scale CCS 2 %/8 % pair: 2.3-2.7x fewer DEM steps; docs/decisions.md)
    "predictor": {"relax_predictor": "linear"},
    # ... its convergence checks: every macro-step bound halved, and the tolerance halved
    "predictor_half_step": {
        "relax_predictor": "linear",
        "radius_step": 0.005,
        "radius_step_minor": 0.02,
        "front_step_d50": 0.125,
        "dt_max": 0.05,
        "dt_min": 1.25e-4,
    },
    "predictor_half_tol": {"relax_predictor": "linear", "relax_tol": 0.02},
    # with the predictor many relaxations end at their first convergence test (the probe: 26 steps): tested
    # every 10 steps instead of 25, the same criterion at a finer granularity
    "predictor_chunk10": {"relax_predictor": "linear", "relax_chunk": 10, "relax_min_steps": 10},
    # the predictor's network with the contacts' tangential springs (added after `predictor` had moved the
    # front-face curve by 3 % RMSE here: sliding surface spheres were held by the shift alone)
    "predictor_shear": {"relax_predictor": "linear_shear"},
    # the baseline with a DEM step 2 % shorter: how far a negligible change of the path moves the curves
    # (the noise floor the candidates are judged against)
    "noise_dt_safety": {"dt_safety": 0.44},
}


COMPACTION_CANDIDATES = {
    # the baseline's DEM step 0.3 of the stable step -> 0.45 (as the disintegration's relaxation)
    "dt_safety045": {"dt_safety": 0.45},
    # ... and the load at a predicted inertial number of 0.012 instead of 0.008 (bound 0.015 instead of 0.01)
    "dt_safety045_I012": {"dt_safety": 0.45, "load_inertial_number": 0.012, "max_inertial_number": 0.015},
    # ... and 0.016 (bound 0.02)
    "dt_safety045_I016": {"dt_safety": 0.45, "load_inertial_number": 0.016, "max_inertial_number": 0.02},
    # ... I 0.012 with the punches' approach at 0.5 m/s instead of 0.2 m/s
    "dt_safety045_I012_approach05": {
        "dt_safety": 0.45,
        "load_inertial_number": 0.012,
        "max_inertial_number": 0.015,
        "approach_speed": 0.5,
    },
}
"""Compaction candidates, each the baseline compaction (:data:`benchmarks.end_to_end.BASELINE`) with the overrides
given, at thesis scale on the same loose fill (PH101 + 5 % CCS, seed 1) as the end-to-end bench's baseline."""


def compaction_scan(workdir: Path, names, jobs: int) -> pd.DataFrame:
    """Run (or reuse) the compaction candidates at thesis scale on one thread each; the baseline is the end-to-end
    bench's ``PH101_CCS5/baseline/compact`` (run there first if missing)."""
    workdir = workdir.resolve()
    comp = {k: v for k, v in BASELINE["compaction"].items() if v is not None}
    base = dict(comp, formulation=FORMULATION, scale=1.0, seed=1)
    ref = PROJECT_ROOT / "runs" / "bench_end_to_end" / FORMULATION / "baseline" / "compact"
    folders = {"baseline": ref}

    def one(name):
        out = workdir / name
        _run("compact.py", dict(base, **COMPACTION_CANDIDATES[name], out=str(out)), out, False)
        return name, out

    _run("compact.py", dict(base, out=str(ref)), ref, False)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        folders.update(dict(pool.map(one, names)))
    rows = []
    for name, out in folders.items():
        man = load_manifest(out, required=True)
        r = man["results"]
        rows.append(
            {
                "run": name,
                "overrides": " ".join(f"{k}={v}" for k, v in COMPACTION_CANDIDATES.get(name, {}).items()) or "-",
                "particles": int(sum(r["particles"].values())),
                "dem_steps": man["dem_steps"],
                "threads": man["parameters"].get("threads", 1),
                "wall_s": round(man["wall_s"], 1),
                "steps_per_phase": " ".join(f"{k}:{v}" for k, v in r.get("steps_per_phase", {}).items()),
                "porosity_in_cylinder_pct": round(100 * r["porosity_in_cylinder_final"], 3),
                "peak_pressure_MPa": round(r["peak_pressure_reported_Pa"] / 1e6, 1),
                "max_inertial_number": round(r["max_inertial_number_loading"], 5),
                "git_commit": man["git_commit"][:12],
            }
        )
    table = pd.DataFrame(rows)
    b = table.iloc[0]
    table["steps_ratio"] = (b["dem_steps"] / table["dem_steps"]).round(3)
    table["porosity_change_pp"] = (table["porosity_in_cylinder_pct"] - b["porosity_in_cylinder_pct"]).round(3)
    return table


REDUCED_COMPACTIONS = {
    "baseline": {},
    "noise_dt_safety029": {"dt_safety": 0.29},
    "dt_safety045_I008": {"dt_safety": 0.45},
    "dt_safety030_I012": {"load_inertial_number": 0.012, "max_inertial_number": 0.015},
    "dt_safety040_I012": {"dt_safety": 0.40, "load_inertial_number": 0.012, "max_inertial_number": 0.015},
    "dt_safety045_I012": {"dt_safety": 0.45, "load_inertial_number": 0.012, "max_inertial_number": 0.015},
    "default_clear_tablet": {
        "dt_safety": 0.40,
        "load_inertial_number": 0.012,
        "max_inertial_number": 0.015,
        "unload_clearance": "tablet",
    },
}
"""The compaction candidates at the validation's scale (0.33), on PH101 22 % (106 MPa) and PH101 + 5 % CCS (162 MPa),
each the baseline compaction with the overrides given; ``noise_dt_safety029`` is the baseline with a 3 % shorter
step (the noise floor); ``default_clear_tablet`` is today's default (the 0.40 / 0.012 numerics and the punch clearance
that ignores spheres stuck to the upper punch), so its change against ``dt_safety040_I012`` is the clearance rule's."""
REDUCED_FORMULATIONS = {
    "PH101_e22": (
        "baseline",
        "noise_dt_safety029",
        "dt_safety045_I008",
        "dt_safety030_I012",
        "dt_safety040_I012",
        "dt_safety045_I012",
        "default_clear_tablet",
    ),
    "PH101_CCS5": ("baseline", "dt_safety040_I012", "dt_safety045_I012", "default_clear_tablet"),
}


def reduced_compaction_scan(workdir: Path, jobs: int) -> pd.DataFrame:
    """Run (or reuse) :data:`REDUCED_COMPACTIONS` at 0.33 scale, one thread each; porosity change against the
    formulation's own baseline."""
    workdir = workdir.resolve()
    comp = {k: v for k, v in BASELINE["compaction"].items() if v is not None}
    plan = [(f, n) for f, names in REDUCED_FORMULATIONS.items() for n in names]

    def one(item):
        form, name = item
        out = workdir / f"{form}_{name}"
        p = dict(comp, formulation=form, scale=0.33, seed=1, **REDUCED_COMPACTIONS[name], out=str(out))
        return item, _run("compact.py", p, out, False)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        mans = dict(pool.map(one, plan))
    rows = []
    for (form, name), man in mans.items():
        r = man["results"]
        rows.append(
            {
                "formulation": form,
                "run": name,
                "overrides": " ".join(f"{k}={v}" for k, v in REDUCED_COMPACTIONS[name].items()) or "-",
                "particles": int(sum(r["particles"].values())),
                "dem_steps": man["dem_steps"],
                "porosity_in_cylinder_pct": round(100 * r["porosity_in_cylinder_final"], 3),
                "git_commit": man["git_commit"][:12],
            }
        )
    table = pd.DataFrame(rows)
    base = table[table["run"] == "baseline"].set_index("formulation")
    table["steps_ratio"] = (table["formulation"].map(base["dem_steps"]) / table["dem_steps"]).round(3)
    table["porosity_change_pp"] = (
        table["porosity_in_cylinder_pct"] - table["formulation"].map(base["porosity_in_cylinder_pct"])
    ).round(3)
    return table


def compaction_section(table: pd.DataFrame, reduced: pd.DataFrame | None = None) -> str:
    lines = [
        "## Speed: compaction candidates (issue 19, benchmark)",
        "",
        "Generated by `python -m benchmarks.speed_scan --compaction`: the thesis-scale PH101 + 5 % CCS loose fill "
        "(Table 5.4's counts, seed 1) pressed to 162 MPa with the baseline compaction and with each candidate (the "
        "baseline with the overrides listed); candidates on one thread each, two or more YADE processes at a time, so "
        "their wall times are upper bounds; DEM steps are machine-independent. Criterion of issue 19: the porosity "
        "inside the tablet within 0.3 points of the baseline's. "
        "Numbers in `docs/validation/speed_scan_compaction.csv`.",
        "",
        md_table(table.drop(columns=["git_commit"])),
        "",
    ]
    for _, row in table.iloc[1:].iterrows():
        ok = abs(row["porosity_change_pp"]) <= 0.3
        lines.append(
            f"- {row['run']}: {row['steps_ratio']:.2f}x fewer DEM steps, porosity {row['porosity_change_pp']:+.2f} "
            f"points: {'within' if ok else 'NOT within'} 0.3 points"
        )
    if reduced is not None:
        lines += [
            "",
            "At the validation's scale (0.33 of the thesis's counts, seed 1), on PH101 22 % (106 MPa) and PH101 + "
            "5 % CCS (162 MPa); `noise_dt_safety029` is the baseline with a 3 % shorter DEM step "
            "(`docs/validation/speed_scan_compaction_reduced.csv`):",
            "",
            md_table(reduced.drop(columns=["git_commit"])),
            "",
        ]
        for _, row in reduced[reduced["run"] != "baseline"].iterrows():
            ok = abs(row["porosity_change_pp"]) <= 0.3
            lines.append(
                f"- {row['formulation']} {row['run']}: {row['steps_ratio']:.2f}x fewer DEM steps, porosity "
                f"{row['porosity_change_pp']:+.2f} points: {'within' if ok else 'NOT within'} 0.3 points"
            )
        lines += [
            "",
            "The default (`compaction.config`: `dt_safety` 0.40, `load_inertial_number` 0.012) was chosen after these "
            "results: 0.45 / 0.012 had been the candidate, and the 0.40, 0.30 / 0.012 and 0.45 / 0.008 levels were run "
            "once it missed the criterion on PH101 22 %. Its thesis-scale run is the `default/compact` stage of the "
            "end-to-end section.",
            "",
            'The punch clearance of `default_clear_tablet` (`unload_clearance = "tablet"`, now the default) was '
            "adopted after reading the thesis-scale default's log: two spheres stuck to the retreating upper punch "
            "held its unloading for 3,100 of 9,700 DEM steps while the old rule waited for every sphere to be below "
            "the punch. Where no sphere sticks it changes nothing (both 0.33-scale tablets: the same runs as "
            "`dt_safety040_I012`, step for step); at thesis scale see the end-to-end section.",
        ]
    return "\n".join(lines)


def disintegration_parameters(compact: Path, out: Path, extra: dict) -> dict:
    p = dict(BASELINE["disintegration"], **extra)
    p = {k: v for k, v in p.items() if v is not None}
    return dict(p, state=str(compact), out=str(out), liquid_mode="model", stop="max", end_time=120.0, vtk=False)


def _run(script: str, params: dict, out: Path, resumable: bool) -> dict:
    """One run of the scan on one thread (:func:`benchmarks.end_to_end.run_stage`: reused, resumed or run)."""
    return run_stage(script, params, out, 1, resumable)


def run(workdir: Path, scale: float, names, jobs: int = 2) -> dict:
    workdir = workdir.resolve()
    compact = workdir / "compact"
    comp = {k: v for k, v in BASELINE["compaction"].items() if v is not None}
    _run("compact.py", dict(comp, formulation=FORMULATION, scale=scale, seed=1, out=str(compact)), compact, False)

    def one(name):
        out = workdir / name
        return name, _run("disintegrate.py", disintegration_parameters(compact, out, CANDIDATES[name]), out, True)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return dict(pool.map(one, names))


def summarise(workdir: Path, names, record: Record | None = None) -> pd.DataFrame:
    """One row per run of ``names``: from its folder when it is finished there, otherwise from ``record`` (the
    committed table, :class:`campaigns.plans.Record`), so that a new machine's report keeps what was measured."""
    series = {n: pd.read_csv(workdir / n / "timeseries.csv") for n in names if (workdir / n / "manifest.json").exists()}
    mans = {n: load_manifest(workdir / n, required=True) for n in series}
    ref = series.get("baseline")
    rows = []
    for name, ts in series.items():
        man, r = mans[name], mans[name]["results"]
        t = ts["time_s"].to_numpy()
        row = {
            "run": name,
            "overrides": " ".join(f"{k}={v}" for k, v in CANDIDATES.get(name, {}).items()) or "-",
            "particles": int(sum(r["particles"].values())),
            "updates": r["updates"],
            "dem_steps": man["dem_steps"],
            "wall_s": round(man["wall_s"], 1),
            "t_stop_s": round(float(t[-1]), 3),
            "t_max_s": round(r["t_max_s"], 4),
            "released_pct": round(100 * r["released_fraction_final"], 2),
            "t_star_max": r["t_star_max"],
            "dem_steps_to_t_max": int(ts.loc[ts["time_s"] >= r["t_max_s"] - 1e-12, "dem_steps"].iloc[0]),
        }
        t_thk, _ = swelling_maximum(t, ts["thickness_swelling_m"])
        row["t_max_thickness_s"] = round(t_thk, 4)
        if ref is not None:
            rr = mans["baseline"]["results"]
            row["steps_ratio"] = round(mans["baseline"]["dem_steps"] / man["dem_steps"], 3)
            row["t_star_max_change_pct"] = round(100 * (r["t_star_max"] / rr["t_star_max"] - 1), 2)
            t_ref_thk, _ = swelling_maximum(ref["time_s"], ref["thickness_swelling_m"])
            row["t_max_thickness_change_pct"] = round(100 * (t_thk / t_ref_thk - 1), 2)
            for col, key in (("swelling_m", "rmse_front_face"), ("thickness_swelling_m", "rmse_thickness")):
                row[key] = round(
                    float(
                        rmse_on_grid(
                            ref["time_s"],
                            normalised_swelling(ref[col].fillna(0.0)),
                            t,
                            normalised_swelling(ts[col].fillna(0.0)),
                        )
                    ),
                    4,
                )
        row["git_commit"] = man["git_commit"][:12]
        rows.append(row)
    record = Record(CSV, "run") if record is None else record
    for name in names:
        if name not in series:
            rows.extend(record.get(name))
    return pd.DataFrame(rows)


MEASURED_ELSEWHERE = {"predictor", "predictor_half_step", "predictor_half_tol", "predictor_chunk10", "predictor_shear"}
"""Candidates measured on 2026-12-18 whose rows never reached the committed table (its report would have dropped
the rows whose folders were gone; the record of those came after): their figures are in ``docs/decisions.md``."""

CRITERIA = {"rmse": 0.02, "t_star_max_pct": 2.0}
"""Issue 19's accuracy figures against the baseline: normalised curves within 2 % RMSE, T*_max within 2 %."""


def within(row) -> bool:
    """Whether a candidate's curves and times of maximum are within :data:`CRITERIA` of the baseline's."""
    return (
        row["rmse_front_face"] <= CRITERIA["rmse"]
        and row["rmse_thickness"] <= CRITERIA["rmse"]
        and abs(row["t_star_max_change_pct"]) <= CRITERIA["t_star_max_pct"]
        and abs(row["t_max_thickness_change_pct"]) <= CRITERIA["t_star_max_pct"]
    )


def section(table: pd.DataFrame, scale: float, pending, checks=(), kept=()) -> str:
    """The speed-scan section: the table, a line per candidate against the criteria, the convergence checks
    (:func:`convergence_checks`) and ``kept``, the sentences saying which rows came from the committed tables."""
    lines = [
        "## Speed: quasi-static numerics candidates (issue 19, benchmark)",
        "",
        "Generated by `make bench-speed-scan` (`python -m benchmarks.speed_scan`): one PH101 + 5 % CCS tablet at "
        f"{scale:g} of the thesis's particle count (the die area scales; fill height, tablet thickness and the front's "
        "transit time stay the thesis's), compacted with the baseline numerics, swollen with the chapter-6 model front "
        "to the stop rule under each candidate (the baseline with the overrides listed), two YADE processes at a time "
        "on one thread each, so wall times compare with each other only; DEM steps are machine-independent. "
        "`rmse_*` is the RMSE of the normalised front-face / thickness swelling against the baseline's, "
        "`*_change_pct` the change of the time of maximum, `released_pct` the share of spheres without contacts "
        "at the end (an output of every run and the break-up issue's observable; not one of issue 19's figures). "
        "Numbers in `docs/validation/speed_scan.csv`, the convergence checks in "
        "`docs/validation/speed_scan_checks.csv`.",
        "",
        *kept,
        md_table(table.drop(columns=["git_commit"])),
        "",
    ]
    if "baseline" in set(table["run"]):
        for _, row in table[table["run"] != "baseline"].iterrows():
            lines.append(
                f"- {row['run']}: {row['steps_ratio']:.2f}x fewer DEM steps than the baseline; front-face RMSE "
                f"{100 * row['rmse_front_face']:.1f} %, thickness RMSE {100 * row['rmse_thickness']:.1f} %, "
                f"T*_max {row['t_star_max_change_pct']:+.1f} %, "
                f"thickness t_max {row['t_max_thickness_change_pct']:+.1f} %: "
                + ("within" if within(row) else "NOT within")
                + " the 2 % criteria"
            )
    if "baseline" in set(table["run"]):
        base_rel = float(table.loc[table["run"] == "baseline", "released_pct"].iloc[0])
        lines.append(
            f"- The disintegration defaults stay the baseline's: a candidate within the criteria that releases more "
            f"spheres than the baseline ({base_rel:.2f} %) is not made the default - a criterion added after these "
            "results had been seen (`docs/decisions.md`, issue 19)."
        )
    for check in checks:
        lines.append(
            f"- convergence check of {check['run']}: {check['check']} - front-face RMSE "
            f"{100 * check['rmse_front_face']:.1f} %, thickness RMSE {100 * check['rmse_thickness']:.1f} %, "
            f"T*_max {check['t_star_max_change_pct']:+.1f} %, "
            f"thickness t_max {check['t_max_thickness_change_pct']:+.1f} %: "
            f"{'within' if check['within_5pct'] else 'NOT within'} the 5 % criteria"
        )
    if pending:
        lines += [
            "",
            "Pending (not finished when this section was written; `make bench-speed-scan` runs them, resuming "
            "interrupted ones): " + ", ".join(pending) + ".",
        ]
        elsewhere = [n for n in pending if n in MEASURED_ELSEWHERE]
        if elsewhere:
            lines += [
                "",
                f"Of these, {', '.join(elsewhere)} were measured on an earlier machine before this table kept the "
                "rows of runs whose folders are gone; their figures are in `docs/decisions.md` (issue 19) until they "
                "are run again.",
            ]
    return "\n".join(lines)


def _curve_figures(a: pd.DataFrame, b: pd.DataFrame, ra: dict, rb: dict) -> dict:
    """RMSE of the normalised front-face and thickness curves of ``b`` against ``a``, and the changes of both
    times of maximum [%]."""
    out = {}
    for col, key in (("swelling_m", "rmse_front_face"), ("thickness_swelling_m", "rmse_thickness")):
        out[key] = float(
            rmse_on_grid(
                a["time_s"],
                normalised_swelling(a[col].fillna(0.0)),
                b["time_s"],
                normalised_swelling(b[col].fillna(0.0)),
            )
        )
    out["t_star_max_change_pct"] = 100 * (rb["t_star_max"] / ra["t_star_max"] - 1)
    ta, _ = swelling_maximum(a["time_s"], a["thickness_swelling_m"])
    tb, _ = swelling_maximum(b["time_s"], b["thickness_swelling_m"])
    out["t_max_thickness_change_pct"] = 100 * (tb / ta - 1)
    return out


CHECKS = (("_half_step", "every macro-step bound halved"), ("_half_tol", "relax_tol halved"))
CHECK_COLUMNS = [
    "run",
    "check",
    "rmse_front_face",
    "rmse_thickness",
    "t_star_max_change_pct",
    "t_max_thickness_change_pct",
    "within_5pct",
    "git_commit",
]


def convergence_checks(workdir: Path, record: Record | None = None) -> list[dict]:
    """The half-step and half-tolerance runs (``<name>_half_step``, ``<name>_half_tol``) against ``<name>``: from
    both folders when both are finished, otherwise from ``record`` (the committed checks table)."""
    record = Record(CHECKS_CSV, ("run", "check")) if record is None else record
    out = []
    for name in CANDIDATES:
        for suffix, what in CHECKS:
            a, b = workdir / name, workdir / f"{name}{suffix}"
            if name.endswith(("_half_step", "_half_tol")):
                continue
            if not all((d / "manifest.json").exists() for d in (a, b)):
                out.extend(record.get((name, what)))
                continue
            fig = _curve_figures(
                pd.read_csv(a / "timeseries.csv"),
                pd.read_csv(b / "timeseries.csv"),
                load_manifest(a)["results"],
                load_manifest(b)["results"],
            )
            fig.update(run=name, check=what, git_commit=load_manifest(b)["git_commit"][:12])
            fig["within_5pct"] = (
                max(fig["rmse_front_face"], fig["rmse_thickness"]) <= 0.05
                and abs(fig["t_star_max_change_pct"]) <= 5
                and abs(fig["t_max_thickness_change_pct"]) <= 5
            )
            out.append(fig)
    return out


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=PROJECT_ROOT / "runs" / "bench_speed_scan")
    ap.add_argument("--scale", type=float, default=0.1, help="particle count relative to the thesis's")
    ap.add_argument("--runs", nargs="*", default=list(CANDIDATES), choices=list(CANDIDATES))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--report-only", action="store_true", help="summarise the finished runs, start nothing")
    ap.add_argument(
        "--compaction",
        nargs="*",
        default=None,
        choices=list(COMPACTION_CANDIDATES),
        help="scan the compaction candidates at thesis scale instead (all if none named)",
    )
    ap.add_argument("--csv", type=Path, default=CSV)
    args = ap.parse_args(argv)
    if args.compaction is not None:
        ctab = compaction_scan(args.workdir / "compaction", args.compaction or list(COMPACTION_CANDIDATES), args.jobs)
        write_csv(PROJECT_ROOT / "docs" / "validation" / "speed_scan_compaction.csv", ctab)
        rtab = reduced_compaction_scan(args.workdir / "compaction_033", args.jobs)
        write_csv(PROJECT_ROOT / "docs" / "validation" / "speed_scan_compaction_reduced.csv", rtab)
        write_section("speed_scan_compaction", compaction_section(ctab, rtab))
        print(ctab.to_string(index=False))
        return 0
    if not args.report_only:
        run(args.workdir, args.scale, args.runs, args.jobs)
    record, check_record = Record(args.csv, "run"), Record(CHECKS_CSV, ("run", "check"))
    table = summarise(args.workdir.resolve(), list(CANDIDATES), record)
    if table.empty:
        print("no finished runs")
        return 1
    checks = convergence_checks(args.workdir.resolve(), check_record)
    write_csv(args.csv, table)
    if checks:
        write_csv(CHECKS_CSV, pd.DataFrame(checks, columns=CHECK_COLUMNS))
    kept = record.text("runs") + check_record.text("convergence checks")
    pending = [n for n in CANDIDATES if n not in set(table["run"])]
    write_section("speed_scan", section(table, args.scale, pending, checks, kept))
    with pd.option_context("display.width", 250, "display.max_columns", 40):
        print(table.to_string(index=False))
    print(f"wrote {args.csv}")
    return 0 if all(math.isfinite(v) for v in table["dem_steps"]) else 1


if __name__ == "__main__":
    sys.exit(main())
