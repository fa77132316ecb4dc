"""Benchmark: when would other stop rules have ended the finished runs, and would they have stopped early?

``make bench-stop-rule`` replays stop-rule variants (:func:`disintegration.macro.replay_stop`) over
the time series of every finished disintegration run with ``stop = "max"`` under ``--runs`` (default
``runs/``) and writes ``docs/validation/stop_rule.csv`` and a generated section: per run and variant
the physical time, DEM steps and wall time at which it would have stopped, the ``t_max`` it would
have reported, and whether that is the run's own ``t_max`` within ``--tolerance`` (2 %): a variant
that reports another maximum stopped early.  The run's own rule is the ``current`` row: it stops
where the run stopped, or not at all if the run ended at its ``end_time`` (``run_stop_reason``).
No simulation runs (seconds); the rows are only as many as the finished runs on the machine.

Variants (each with the run's own ``stop_rel_tol`` and ``stop_min_hold``):

``current``         hold 0.5 t_max, and the front through the tablet (the default)
``hold_0.25``       hold 0.25 t_max, front through
``hold_0.1``        hold 0.1 t_max, front through
``no_front_wait``   hold 0.5 t_max, without waiting for the front
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from campaigns.plans import Record
from campaigns.sections import SECTIONS, md_table, write_section
from disintegration.macro import StopRule, replay_stop, stop_measure_series
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import finished_manifest

VARIANTS = {
    "current": dict(hold=0.5, front_wait=True),
    "hold_0.25": dict(hold=0.25, front_wait=True),
    "hold_0.1": dict(hold=0.1, front_wait=True),
    "no_front_wait": dict(hold=0.5, front_wait=False),
}


def finished_runs(root: Path) -> list[Path]:
    """Finished disintegration run folders under ``root`` that stopped on the maximum rule (symbolic links to
    folders followed: a campaign's ``runs/`` folder may live in another checkout)."""
    out = []
    for folder, dirs, files in os.walk(root, followlinks=True):
        dirs[:] = sorted(d for d in dirs if not d.startswith("checkpoint"))
        if "manifest.json" not in files:
            continue
        man = finished_manifest(Path(folder))
        if man and man.get("kind") == "disintegration" and (man.get("parameters") or {}).get("stop") == "max":
            out.append(Path(folder))
    return sorted(out)


def replay(run: Path, tolerance: float) -> list[dict]:
    """One row per variant for the finished run in ``run``."""
    man = finished_manifest(run)
    par, res = man["parameters"], man["results"]
    ts = pd.read_csv(run / "timeseries.csv")
    t, s = stop_measure_series(ts.to_dict("records"), par.get("stop_measure", "front_face"))
    front_done = (ts["front_depth_m"] >= res["h0_m"]) | (ts["wetted_fraction"] >= 0.999)
    own_t_max = {
        "front_face": res["t_max_s"],
        "thickness": res.get("t_max_thickness_s"),
        "holder": res.get("t_max_holder_s"),
    }[par.get("stop_measure", "front_face")]
    rows = []
    for name, v in VARIANTS.items():
        rule = StopRule(v["hold"], par["stop_rel_tol"], res["stop_min_hold_s"])
        k = replay_stop(t, s, front_done.to_numpy() if v["front_wait"] else np.ones(len(t), bool), rule)
        row = {
            "run": str(run.relative_to(PROJECT_ROOT)) if run.is_relative_to(PROJECT_ROOT) else str(run),
            "particles": int(sum(res["particles"].values())),
            "variant": name,
        }
        if k is None:
            row.update(stopped=False)
        else:
            t_max = rule.t_max
            row.update(
                stopped=True,
                stop_time_s=round(t[k], 4),
                dem_steps=int(ts["dem_steps"].iloc[k]),
                wall_s=round(float(ts["wall_s"].iloc[k]), 1),
                t_max_s=round(t_max, 4),
                same_maximum=bool(abs(t_max - own_t_max) <= tolerance * own_t_max),
                wall_share=round(float(ts["wall_s"].iloc[k]) / man["wall_s"], 3),
                dem_steps_share=round(int(ts["dem_steps"].iloc[k]) / man["dem_steps"], 3),
            )
        rows.append(row)
    return rows


CSV = SECTIONS / "stop_rule.csv"


def table(root: Path, tolerance: float, record: Record | None = None) -> pd.DataFrame:
    """Every variant's row for every finished run under ``root``, and the committed rows (``record``, default
    :data:`CSV`) of runs whose folders are not there: a replay on a new machine keeps what was measured."""
    record = record or Record(CSV, ("run", "variant"), measured="variant")
    rows = [row for run in finished_runs(root) for row in replay(run, tolerance)]
    here = {r["run"] for r in rows}
    kept = [r for key in record.rows if key[0] not in here for r in record.get(key)]
    return pd.DataFrame(kept + rows)


def section(df: pd.DataFrame, tolerance: float, record: Record | None = None) -> str:
    lines = [
        "## Stop rule: when other rules would have stopped the finished runs (benchmark)",
        "",
        "Generated by `make bench-stop-rule` (`python -m benchmarks.stop_rule`): the stop-rule variants of "
        '`benchmarks/stop_rule.py` replayed over the time series of every finished `stop = "max"` disintegration '
        f"run on this machine; `same_maximum`: the variant's t_max is the run's own within {100 * tolerance:g} %; "
        "`wall_share`: its stop's wall time over the run's. Numbers in `docs/validation/stop_rule.csv`.",
        "",
    ]
    if not len(df):
        return "\n".join(lines + ["No finished run to replay yet.", ""])
    lines += (record.text("runs' variant rows") if record else []) + [md_table(df), ""]
    for name in VARIANTS:
        g = df[(df["variant"] == name) & df["stopped"]]
        if len(g):
            lines.append(
                f"- `{name}`: stopped {len(g)} of {int((df['variant'] == name).sum())} runs, the same maximum in "
                f"{int(g['same_maximum'].sum())}, at {100 * g['wall_share'].mean():.0f} % of the runs' wall time "
                "on average."
            )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.stop_rule", description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=Path, default=PROJECT_ROOT / "runs")
    ap.add_argument("--tolerance", type=float, default=0.02)
    args = ap.parse_args(argv)
    record = Record(CSV, ("run", "variant"), measured="variant")
    df = table(args.runs, args.tolerance, record)
    write_csv(CSV, df)
    print(f"wrote {write_section('stop_rule', section(df, args.tolerance, record))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
