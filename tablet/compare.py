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
    "disintegration_time_s",
    "largest_fragment_final_pct",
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
        # break-up (wet_bonds = 1 in [run.disintegration]): when the largest fragment fell below 10 % of the mass
        "disintegration_time_s": _disintegration(r, p),
        "largest_fragment_final_pct": round(100 * r["largest_fragment_mass_fraction_final"], 1)
        if r.get("largest_fragment_mass_fraction_final") is not None
        else math.nan,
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
        "warnings": "; ".join([*(man.get("formulation_file") or {}).get("warnings", []), *man.get("warnings", [])]),
        "file": str(pl.file),
    }


def _disintegration(r: dict, p: dict):
    """The disintegration time [s] for the ranking: a number, "never" (the model was on, no break-up in the run)
    or "-" (the wet-bond model was off: no break-up is simulated)."""
    if not p.get("wet_bonds"):
        return "-"
    t = r.get("disintegration_time_s")
    return "never" if t is None else round(t, 2)


def rank(rows: list[dict]) -> pd.DataFrame:
    """By the disintegration time when every formulation ran the wet-bond model (disintegrated ones first,
    earliest first); otherwise confirmed swelling maxima first, each group by ``t_max_s`` (earliest first)."""
    df = pd.DataFrame(rows)
    times = df["disintegration_time_s"] if "disintegration_time_s" in df else pd.Series(["-"] * len(df))
    if len(df) and not (times == "-").any():
        num = pd.to_numeric(times, errors="coerce")
        df = df.assign(_never=num.isna(), _t=num.fillna(math.inf))
        df = df.sort_values(["_never", "_t", "t_max_s"]).drop(columns=["_never", "_t"]).reset_index(drop=True)
        df.insert(0, "rank", range(1, len(df) + 1))
        return df[RANKING_COLUMNS]
    df = df.sort_values(["maximum_confirmed", "t_max_s"], ascending=[False, True]).reset_index(drop=True)
    df.insert(0, "rank", range(1, len(df) + 1))
    return df[RANKING_COLUMNS]


def markdown(df: pd.DataFrame) -> str:
    """The ranking as a markdown table (for docs/formulations.md and a user's notes)."""
    cells = [[("" if isinstance(v, float) and math.isnan(v) else str(v)) for v in row] for row in df.itertuples(False)]
    lines = ["| " + " | ".join(df.columns) + " |", "|" + "|".join("---" for _ in df.columns) + "|"]
    return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in cells]) + "\n"


def _stages(pl: Plan, log=print) -> dict:
    """The YADE stages of one plan (no report: the report draws with matplotlib, which is not thread-safe), logged
    with its name: what a thread or a Dask worker runs."""
    return run_formulation(pl, log=lambda m: log(f"[{pl.name}] {m}"), report=False)


def _run_dask(plans: list[Plan], jobs: int, scheduler: str | None, log) -> list[dict]:
    """Each plan a Dask task: on a local cluster of ``jobs`` single-thread workers bound to 127.0.0.1, or on the
    cluster at ``scheduler`` (whose workers see the same files; docs/doe.md)."""
    from distributed import Client

    from doe.backends import local_cluster

    cluster = None if scheduler else local_cluster(jobs)
    client = Client(scheduler, timeout="30s") if scheduler else Client(cluster)
    try:
        log(f"[dask] scheduler {client.scheduler.address}")
        futures = [client.submit(_stages, pl, key=f"tablet-{pl.name}", pure=False, retries=0) for pl in plans]
        return client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def compare(
    plans: list[Plan], out, jobs: int = 1, log=print, backend: str = "local", scheduler: str | None = None
) -> pd.DataFrame:
    """Run every plan (``jobs`` at a time: threads here, or Dask workers with ``backend = "dask"``), rank them,
    write ``ranking.csv`` and one comparison report."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = [p.name for p in plans]
    if len(set(names)) != len(names):
        raise ValueError(f"two files name the same formulation: {names}")
    if backend not in ("local", "dask"):
        raise ValueError(f"backend = {backend!r}; allowed: 'local' or 'dask'")

    if backend == "dask":
        mans = _run_dask(plans, jobs, scheduler, log)
    else:
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            mans = list(pool.map(lambda pl: _stages(pl, log), plans))
    from analysis.report import build_report  # after the pool: one report of all, drawn in this thread

    table = rank([ranking_row(pl, man) for pl, man in zip(plans, mans)])
    write_csv(out / "ranking.csv", table)
    write_text(out / "ranking.md", markdown(table))

    by_break_up = len(table) and not (table["disintegration_time_s"] == "-").any()
    note = (
        (
            "Ranked by the disintegration time (the largest fragment below 10 % of the mass; wet-bond model, whose "
            "wet factor and time constant are assumed, docs/validation.md), those that disintegrated first. "
            if by_break_up
            else "Ranked by the time of the front-face swelling maximum t_max in seconds (confirmed maxima first). "
        )
        + "T* = t D / H0^2 is scaled by each formulation's main material's D (d_for_t_star_um2_s) and its own H0, so "
        "T* of two formulations are not on one scale. Warnings: what each formulation file did not give and what "
        "was used."
    )
    report = build_report(
        [Path(pl.disintegration["out"]) for pl in plans], out=out / "report.html", lead=("Ranking", table, note)
    )
    log(f"ranking: {out / 'ranking.csv'}; report (every formulation's runs, ranking first): {report}")
    return table
