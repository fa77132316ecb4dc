"""How far off the ETA of the run logs was: every finished run under ``runs/``, its ETA against the wall time it
really still took (``make bench-eta``, seconds, no simulation).

Each progress line of a ``log.txt`` (``[ wall s] ... | pct % | ETA ...``, :class:`runfolder.progress.ProgressLog`)
is read back.  For the lines nearest 10, 25, 50, 75 and 90 % done, ``eta_over_actual`` is the ETA printed there
divided by the wall time from that line to the run's last line.  Only single-segment runs are used (a resumed
run's log restarts its clock).  Writes ``docs/validation/eta_accuracy.csv`` and a section.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from campaigns.plans import Record
from campaigns.sections import SECTIONS, md_table, write_section
from disintegration.macro import disintegration_end_s
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import finished_manifest

LINE = re.compile(r"^\[\s*([0-9.]+) s\] .*\|\s*([0-9.]+) % \| ETA\s+(\S+)(?: s)?\s*$")
MARKS = (10, 25, 50, 75, 90)


def parse_eta(text: str) -> float | None:
    """Seconds of an ETA as :func:`runfolder.progress.format_duration` prints it (``"125"``, ``"2:05:00"``)."""
    if text == "?":
        return None
    if ":" in text:
        h, m, s = (int(v) for v in text.split(":"))
        return 3600.0 * h + 60.0 * m + s
    return float(text)


def log_rows(log: Path) -> pd.DataFrame:
    rows = []
    for line in log.read_text(errors="replace").splitlines():
        m = LINE.match(line)
        if m:
            rows.append({"wall_s": float(m[1]), "pct": float(m[2]), "eta_s": parse_eta(m[3])})
    return pd.DataFrame(rows, columns=["wall_s", "pct", "eta_s"])


def run_rows(run: Path, man: dict) -> list[dict]:
    df = log_rows(run / "log.txt")
    if len(df) < 10 or (np.diff(df.wall_s) < 0).any():
        return []
    end = float(df.wall_s.iloc[-1])
    out = []
    for mark in MARKS:
        k = int((df.pct - mark).abs().idxmin())
        r = df.iloc[k]
        actual = end - r.wall_s
        if r.eta_s is None or not actual > 0 or abs(r.pct - mark) > 5:
            continue
        out.append(
            {
                "run": str(run.relative_to(PROJECT_ROOT)) if run.is_relative_to(PROJECT_ROOT) else str(run),
                "kind": man["kind"],
                "stop": (man.get("parameters") or {}).get("stop", "-") if man["kind"] == "disintegration" else "-",
                "mark_pct": mark,
                "pct_done": round(float(r.pct), 1),
                "eta_s": round(float(r.eta_s), 1),
                "actual_remaining_s": round(actual, 1),
                "eta_over_actual": round(float(r.eta_s) / actual, 3),
                "git_commit": str(man.get("git_commit", ""))[:12],
            }
        )
    return out


CSV = SECTIONS / "eta_accuracy.csv"
COLUMNS = [
    "run",
    "kind",
    "stop",
    "mark_pct",
    "pct_done",
    "eta_s",
    "actual_remaining_s",
    "eta_over_actual",
    "git_commit",
]
"""``stop``: a disintegration's stop rule (``max``, ``disintegrated``, ``end_time``; ``unrecorded`` in rows written
before the column), which sets what its progress line counts to; ``git_commit``: the run's, so that an ETA printed
by an older estimator can be told apart."""


def logs(root: Path) -> list[Path]:
    """Every ``log.txt`` under ``root``, linked folders followed (a campaign's runs may live in another checkout)."""
    return sorted(Path(d) / "log.txt" for d, _, files in os.walk(root, followlinks=True) if "log.txt" in files)


def table(root: Path = PROJECT_ROOT / "runs", record: Record | None = None) -> pd.DataFrame:
    """One row per finished single-segment run under ``root`` and mark, and the committed rows (``record``, default
    :data:`CSV`) of runs whose folders are not there."""
    record = record or Record(CSV, ("run", "mark_pct"), measured="eta_over_actual")
    rows = []
    for log in logs(root):
        run = log.parent
        man = finished_manifest(run)
        if man is None or man.get("kind") not in ("compaction", "disintegration"):
            continue
        if len((man.get("results") or {}).get("git_commits_all_segments") or [1]) > 1:
            continue
        rows.extend(run_rows(run, man))
    here = {r["run"] for r in rows}
    kept = [r for key in record.rows if key[0] not in here for r in record.get(key)]
    return pd.DataFrame(kept + rows, columns=COLUMNS)


REPLAY_MARKS = (0.25, 0.5, 0.75, 0.9)
REPLAY_WINDOW = 10
"""Updates the driver's break-up estimate looks back over (``disintegration.driver.ETA_WINDOW``)."""


def break_up_replay(root: Path = PROJECT_ROOT / "runs") -> pd.DataFrame:
    """The expected end of every finished ``stop = "disintegrated"`` run under ``root``, replayed from its time series
    at 25, 50, 75 and 90 % of its physical time: the physical time still to go that ``end_time`` (the estimate
    before) and :func:`disintegration.macro.disintegration_end_s` (since) predicted, over what was really left.
    Unlike the ETA rows this needs no log of the new estimator: the estimate is a function of the series."""
    rows = []
    for log in logs(root):
        man = finished_manifest(log.parent)
        par = (man or {}).get("parameters") or {}
        if not man or man.get("kind") != "disintegration" or par.get("stop") != "disintegrated":
            continue
        ts = pd.read_csv(log.parent / "timeseries.csv")
        t, f = ts["time_s"].to_numpy(float), ts["largest_fragment_mass_fraction"].to_numpy(float)
        for q in REPLAY_MARKS:
            k = max(int(np.searchsorted(t, q * t[-1])), 1)
            left = t[-1] - t[k] if k < len(t) else 0.0
            if not left > 0:
                continue
            window = slice(max(0, k - REPLAY_WINDOW), k + 1)
            new = disintegration_end_s(t[window], f[window], par.get("disintegrated_below", 0.1), par["end_time"])
            rows.append(
                {
                    "run": str(log.parent.relative_to(root)),
                    "mark_pct": round(100 * q),
                    "end_time_over_actual": round((par["end_time"] - t[k]) / left, 3),
                    "estimate_over_actual": round((new - t[k]) / left, 3),
                }
            )
    return pd.DataFrame(rows, columns=["run", "mark_pct", "end_time_over_actual", "estimate_over_actual"])


def replay_text(df: pd.DataFrame) -> str:
    """The replay's medians per mark in a sentence (empty without break-up runs)."""
    if df.empty:
        return ""
    med = df.groupby("mark_pct")[["end_time_over_actual", "estimate_over_actual"]].median()
    marks = ", ".join(f"{m} %: {r.end_time_over_actual:.2f} -> {r.estimate_over_actual:.2f}" for m, r in med.iterrows())
    return (
        'Break-up runs (`stop = "disintegrated"`), their expected end replayed from the time series of the '
        f"{df['run'].nunique()} finished ones here (physical time still to go as predicted, over what was left; "
        f"median): counting to `end_time` (before) -> the largest fragment's recent fall (since) at {marks}.\n"
    )


def section(df: pd.DataFrame, record: Record | None = None, replay: pd.DataFrame | None = None) -> str:
    head = (
        "## ETA of the run logs against the time really left (benchmark)\n\n"
        "Generated by `make bench-eta` (`python -m benchmarks.eta_accuracy`): every finished single-segment "
        "compaction and disintegration under `runs/` on this machine, the ETA its log printed nearest 10, 25, 50, 75 "
        "and 90 % done, divided by the wall time it then really took (`eta_over_actual`: 1 is exact, below 1 too "
        "optimistic). Numbers in `docs/validation/eta_accuracy.csv`.\n"
    )
    if df.empty:
        return head + "\nNo finished run with a progress log was found.\n"
    df = df.assign(stop=df["stop"].where(df["stop"].notna(), np.where(df["kind"] == "compaction", "-", "unrecorded")))
    summary = (
        df.groupby(["kind", "stop", "mark_pct"])
        .eta_over_actual.agg(runs="count", median="median", min="min", max="max")
        .reset_index()
    )
    worst = summary.loc[summary["median"].sub(1).abs().idxmax()]
    head += (
        f"\nThe ETA is furthest off for {worst.kind}"
        + (f" (stop = {worst.stop})" if worst.stop != "-" else "")
        + f" at about {worst.mark_pct} % done: the median run's ETA was "
        f"{worst['median']:.2f} times the time it then took.\n"
    )
    kept = record.text("runs' rows") if record else []
    table_md = md_table(summary, {"median": ".3g", "min": ".3g", "max": ".3g"})
    return "\n".join([head, *kept, table_md, "", replay_text(replay if replay is not None else pd.DataFrame())])


def main(argv=None) -> int:
    record = Record(CSV, ("run", "mark_pct"), measured="eta_over_actual")
    df = table(record=record)
    write_csv(CSV, df)
    print(f"wrote {write_section('eta_accuracy', section(df, record, break_up_replay()))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
