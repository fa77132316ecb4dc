"""The break-up study's tables of finished runs (or, where a run folder is gone, the committed record): the
small tablet's convergence runs, the diagnostics, the packings of the ensemble checks and the larger tablet."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..plans import Record, finished
from ..sections import SECTIONS
from .plan import (
    CHECKS,
    LARGER_SEEDS,
    LARGER_VARIANTS,
    RULES,
    VARIANT_RUNS,
    WORKDIR,
    disintegration_plan,
    larger_name,
    off_plan,
    packings,
    replicate_name,
)

CSV = SECTIONS / "break_up.csv"
CONVERGENCE_CSV = SECTIONS / "break_up_convergence.csv"
DIAGNOSTICS_CSV = SECTIONS / "break_up_diagnostics.csv"
LARGER_CSV = SECTIONS / "break_up_larger.csv"

COLUMNS = [
    "hold_rule",
    "setting",
    "formulation",
    "wet_bond_factor",
    "wet_bond_time_s",
    "disintegration_time_s",
    "t_star_disintegration",
    "time_to_50pct_carried_away_s",
    "time_to_50pct_released_s",
    "largest_fragment_final_pct",
    "fragments_carried_away",
    "t_max_s",
    "t_star_max",
    "eps0_pct",
    "stop_reason",
    "dem_steps",
    "wall_s",
    "particles",
    "git_commit",
]


def run_row(name: str, man: dict) -> dict:
    r, p = man["results"], man["parameters"]
    nan = math.nan
    return {
        "run": name,
        "hold_rule": p.get("hold_rule", "pressed"),
        "wet_bond_factor": p.get("wet_bond_factor"),
        "wet_bond_time_s": p.get("wet_bond_time"),
        "disintegration_time_s": r.get("disintegration_time_s") if r.get("disintegration_time_s") is not None else nan,
        "t_star_disintegration": r.get("t_star_disintegration") if r.get("t_star_disintegration") is not None else nan,
        "time_to_50pct_carried_away_s": r.get("time_to_50pct_carried_away_s")
        if r.get("time_to_50pct_carried_away_s") is not None
        else nan,
        "time_to_50pct_released_s": r.get("time_to_50pct_released_s")
        if r.get("time_to_50pct_released_s") is not None
        else nan,
        "largest_fragment_final_pct": 100 * r.get("largest_fragment_mass_fraction_final", nan),
        "fragments_carried_away": r.get("fragments_carried_away"),
        "t_max_s": r.get("t_max_s"),
        "t_star_max": r.get("t_star_max"),
        "eps0_pct": 100 * r.get("eps0", nan),
        "stop_reason": r.get("stop_reason"),
        "dem_steps": man.get("dem_steps"),
        "wall_s": round(float(man.get("wall_s", nan)), 1),
        "particles": int(sum(r.get("particles", {}).values())),
        "git_commit": man.get("git_commit"),
    }


CONVERGENCE_RUNS = (
    "small",
    "small_realtime",
    "small_half_step",
    "small_half_tol",
    "small_quarter_step",
    "small_dt_safety_0.44",
    "small_dt_safety_0.46",
    "small_growth",
    "small_growth_half_step",
)


def convergence(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The small tablet under each hold rule: default, half step, half tolerance (and the other variants), and the
    model off to the same time; each rule's runs against its own default (rows of runs whose folders are gone
    from ``record``, default the committed table)."""
    record = record or Record(CONVERGENCE_CSV, "run", measured="dem_steps")
    plan = disintegration_plan(workdir)
    rows, pending = [], []
    for rule, prefix in RULES.items():
        names = [prefix + n for n in CONVERGENCE_RUNS if prefix + n in plan]
        small = finished(plan[prefix + "small"])
        if small is not None and small["results"].get("disintegration_time_s"):
            plan.update(off_plan(workdir, small["results"]["disintegration_time_s"], f"{prefix}small_off"))
        names.append(f"{prefix}small_off")
        ref = math.nan
        for name in names:
            p = plan.get(name)
            man = finished(p) if p else None
            if man is None:
                kept = record.get(name)
                if not kept:
                    pending.append(name)
                    continue
                row = kept[0]
                if name == prefix + "small":
                    ref = row["disintegration_time_s"]
                row["disintegration_time_vs_default_pct"] = 100 * (row["disintegration_time_s"] / ref - 1)
                rows.append(row)
                continue
            ts = pd.read_csv(Path(p["out"]) / "timeseries.csv")
            t_end = float(ts["time_s"].iloc[-1])
            row = run_row(name, man)
            phases = man["results"].get("wall_by_phase_s", {})
            row.update(
                hold_rule=rule,
                bond_wall_s=phases.get("bonds", 0.0) + phases.get("detach", 0.0),
                t_end_s=t_end,
                dem_steps_per_s=man["dem_steps"] / t_end if t_end > 0 else math.nan,
                wall_s_per_s=float(man["wall_s"]) / t_end if t_end > 0 else math.nan,
            )
            if name == prefix + "small":
                ref = row["disintegration_time_s"]
            row["disintegration_time_vs_default_pct"] = 100 * (row["disintegration_time_s"] / ref - 1)
            rows.append(row)
    return pd.DataFrame(rows), pending


DIAGNOSTICS = (
    "force_small",
    "force_small_half_step",
    "force_small_quarter_step",
    "force_small_pl",
    "force_small_pl_half_step",
    "force_small_pl_half_tol",
    "force_small_front_off",
    "force_small_front_off_half_step",
)
"""The small tablet's runs that separate the model front's step dependence from the break-up's (added after the
force rule's half step): the power-law front, and the model front with the model off."""


FRONT_TIMES = (1.0, 2.0, 3.0, 4.0)


def diagnostics(workdir: Path = WORKDIR, record: Record | None = None) -> pd.DataFrame:
    """Per finished diagnostic run (or recorded one, ``record``, default the committed table): front,
    disintegration time against its default, and the front depth and wetted-zone porosity at :data:`FRONT_TIMES`."""
    record = record or Record(DIAGNOSTICS_CSV, "run", measured="front")
    plan, rows = disintegration_plan(workdir), []
    for name in DIAGNOSTICS:
        man = finished(plan[name])
        if man is None:
            for r in record.get(name):
                rows.append({k: v for k, v in r.items() if k != "disintegration_time_vs_default_pct"})
            continue
        ts = pd.read_csv(Path(plan[name]["out"]) / "timeseries.csv")
        t = ts["time_s"].to_numpy()
        row = {
            "run": name,
            "front": man["parameters"]["liquid_mode"],
            "wet_bonds": bool(man["parameters"].get("wet_bonds")),
            "disintegration_time_s": man["results"].get("disintegration_time_s") or math.nan,
        }
        for x in FRONT_TIMES:
            inside = x <= t[-1]
            row[f"front_um_at_{x:g}s"] = (
                round(1e6 * float(np.interp(x, t, ts["front_depth_m"])), 1) if inside else math.nan
            )
            row[f"eps_wetted_at_{x:g}s"] = round(float(np.interp(x, t, ts["eps_wetted"])), 3) if inside else math.nan
        rows.append(row)
    df = pd.DataFrame(rows)
    if len(df):
        ref = {"model": "force_small", "power_law": "force_small_pl"}
        by = df.set_index("run")["disintegration_time_s"]
        df["disintegration_time_vs_default_pct"] = [
            100 * (r.disintegration_time_s / by[ref[r.front]] - 1) if ref.get(r.front) in by.index else math.nan
            for r in df.itertuples()
        ]
    return df


REPLICATES_CSV = SECTIONS / "break_up_replicates.csv"
VARIANTS = {"half_step": "_half_step", "half_tol": "_half_tol"}


def replicates(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The static rule's convergence runs per fill seed of the small tablet (:func:`seeds_of_the_small_tablet`):
    each seed's default disintegration time and each variant's (:data:`VARIANT_RUNS`) change against it [%];
    a run whose folder is gone is taken from ``record`` (default: the committed table)."""
    record = record or Record(REPLICATES_CSV, "seed")
    plan, rows, pending = disintegration_plan(workdir), [], []
    for seed in packings("fixed"):
        row = {"seed": seed}
        names = {"default": replicate_name(seed)} | {v: replicate_name(seed, s) for v, s in VARIANT_RUNS.items()}
        times = {}
        for v, name in names.items():
            if name not in plan:  # a variant this packing does not have (FIXED_SEEDS)
                times[v] = row[f"{v}_disintegration_time_s"] = math.nan
                continue
            man = finished(plan[name])
            t = (man["results"].get("disintegration_time_s") if man else None) or math.nan
            if man is None:
                kept = (record.rows.get(seed) or [{}])[0].get(f"{v}_disintegration_time_s")
                if kept is not None and np.isfinite(kept):
                    record.get(seed)
                    t = float(kept)
                else:
                    pending.append(name)
            times[v] = t
            row[f"{v}_disintegration_time_s"] = t
        for v in VARIANT_RUNS:
            row[f"{v}_vs_default_pct"] = 100 * (times[v] / times["default"] - 1)
        for check, runs in CHECKS.items():
            if check != "tied":  # the tied check is the *_vs_default_pct columns
                base = times[variant_of(runs.get("default", ""))]
                for v in VARIANTS:
                    row[check_column(check).format(v)] = 100 * (times[variant_of(runs[v])] / base - 1)
        rows.append(row)
    return pd.DataFrame(rows), pending


def larger(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The check on the larger tablet (:data:`LARGER_SEEDS`): per packing its default disintegration time, the half
    step's and the half tolerance's, and their changes against it [%]; a run whose folder is gone is taken from
    ``record`` (default: the committed table), the rest is pending."""
    record = record or Record(LARGER_CSV, "seed")
    plan, rows, pending = disintegration_plan(workdir), [], []
    for seed in LARGER_SEEDS:
        row, kept = {"seed": seed, "particles": math.nan}, (record.rows.get(seed) or [{}])[0]
        for variant in LARGER_VARIANTS:
            col = f"{variant.lstrip('_') or 'default'}_disintegration_time_s"
            man = finished(plan[larger_name(seed, variant)])
            t = (man["results"].get("disintegration_time_s") if man else None) or math.nan
            steps = col.replace("disintegration_time_s", "dem_steps")
            if man is not None:
                row["particles"] = int(sum(man["results"].get("particles", {}).values()))
                row[steps], row["git_commit"] = man.get("dem_steps"), man.get("git_commit")
            elif kept.get(col) is not None and np.isfinite(kept[col]):
                record.get(seed)
                t, row["particles"], row[steps] = float(kept[col]), kept.get("particles"), kept.get(steps)
                row["git_commit"] = kept.get("git_commit")
            else:
                pending.append(larger_name(seed, variant))
            row[col] = t
        for v in VARIANTS:
            row[f"{v}_vs_default_pct"] = 100 * (
                row[f"{v}_disintegration_time_s"] / row["default_disintegration_time_s"] - 1
            )
        rows.append(row)
    cols = ["seed", "particles"] + [f"{v}_disintegration_time_s" for v in ("default", *VARIANTS)]
    cols += [f"{v}_vs_default_pct" for v in VARIANTS] + [f"{v}_dem_steps" for v in ("default", *VARIANTS)]
    df = pd.DataFrame(rows)
    return df[[c for c in cols + ["git_commit"] if c in df]], pending


def variant_of(suffix: str) -> str:
    return {s: v for v, s in VARIANT_RUNS.items()}[suffix] if suffix else "default"


def check_column(check: str) -> str:
    """The replicates table's column (``.format(variant)``) of a check's change against its own default [%]."""
    return "{}_vs_default_pct" if check == "tied" else check + "_{}_vs_its_default_pct"
