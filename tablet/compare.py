"""Several formulation files, run (what is missing) and ranked (``python -m tablet compare``).

The ranking is by the physical time of the swelling maximum, ``t_max`` [s]: T* = t D / H0^2 (Eq. 5.14) is
scaled by each formulation's main-material D and its own H0, so two formulations' T* are not on one scale
(the table gives T*_max with the D it is scaled by).  Runs whose swelling maximum was not confirmed (the run
ended at ``end_time`` first) are ranked after the others and say so.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd

from runfolder.files import write_csv, write_text

from .pipeline import Plan, run_formulation

RANKING_COLUMNS = [
    "rank",
    "formulation",
    "t_max_s",
    "t_star_max",
    "d_for_t_star_um2_s",
    "maximum_confirmed",
    "swelling_max_um",
    "time_to_50pct_released_s",
    "eps0_pct",
    "z",
    "z_source",
    "liquid_mode",
    "stop_reason",
    "particles",
    "warnings",
    "file",
]


def ranking_row(pl: Plan, man: dict) -> dict:
    r, p = man["results"], man["parameters"]
    t50 = r.get("time_to_50pct_released_s")
    return {
        "formulation": pl.name,
        "t_max_s": round(r["t_max_s"], 3),
        "t_star_max": round(r["t_star_max"], 5),
        "d_for_t_star_um2_s": round(1e12 * r["diffusivity_for_t_star_m2_s"], 2),
        "maximum_confirmed": "maximum passed" in str(r["stop_reason"]),
        "swelling_max_um": round(1e6 * r["swelling_max_m"], 2),
        "time_to_50pct_released_s": "never" if t50 is None else round(t50, 2),
        "eps0_pct": round(100 * r["eps0"], 2),
        "z": p.get("z") if p["liquid_mode"] == "model" else math.nan,
        # "calibrated" reads Table 6.4 or, for a formulation file, the z the file gives (params.use_formulation_file)
        "z_source": (
            ("formulation file" if man.get("formulation_file") and p.get("z_source") == "calibrated" else p["z_source"])
            if p["liquid_mode"] == "model"
            else "-"
        ),
        "liquid_mode": p["liquid_mode"],
        "stop_reason": r["stop_reason"],
        "particles": int(sum(r["particles"].values())),
        "warnings": "; ".join((man.get("formulation_file") or {}).get("warnings", [])),
        "file": str(pl.file),
    }


def rank(rows: list[dict]) -> pd.DataFrame:
    """Confirmed maxima first, each group by ``t_max_s`` (earliest first)."""
    df = pd.DataFrame(rows)
    df = df.sort_values(["maximum_confirmed", "t_max_s"], ascending=[False, True]).reset_index(drop=True)
    df.insert(0, "rank", range(1, len(df) + 1))
    return df[RANKING_COLUMNS]


def markdown(df: pd.DataFrame) -> str:
    """The ranking as a markdown table (for docs/formulations.md and a user's notes)."""
    cells = [[("" if isinstance(v, float) and math.isnan(v) else str(v)) for v in row] for row in df.itertuples(False)]
    lines = ["| " + " | ".join(df.columns) + " |", "|" + "|".join("---" for _ in df.columns) + "|"]
    return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in cells]) + "\n"


def compare(plans: list[Plan], out, jobs: int = 1, log=print) -> pd.DataFrame:
    """Run every plan (``jobs`` at a time), rank them, write ``ranking.csv`` and one comparison report."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = [p.name for p in plans]
    if len(set(names)) != len(names):
        raise ValueError(f"two files name the same formulation: {names}")

    def one(pl):  # the YADE stages only: the report draws with matplotlib, which is not thread-safe
        return run_formulation(pl, log=lambda m, n=pl.name: log(f"[{n}] {m}"), report=False)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        mans = list(pool.map(one, plans))
    from analysis.report import build_report  # after the pool: one report of all, drawn in this thread

    table = rank([ranking_row(pl, man) for pl, man in zip(plans, mans)])
    write_csv(out / "ranking.csv", table)
    write_text(out / "ranking.md", markdown(table))

    note = (
        "Ranked by the time of the front-face swelling maximum t_max in seconds (confirmed maxima first): T* = t D / "
        "H0^2 is scaled by each formulation's main material's D (d_for_t_star_um2_s) and its own H0, so T* of two "
        "formulations are not on one scale. Warnings: what each formulation file did not give and what was used."
    )
    report = build_report(
        [Path(pl.disintegration["out"]) for pl in plans], out=out / "report.html", lead=("Ranking", table, note)
    )
    log(f"ranking: {out / 'ranking.csv'}; report (every formulation's runs, ranking first): {report}")
    return table
