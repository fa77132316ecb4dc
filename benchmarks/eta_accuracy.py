"""How far off the ETA of the run logs was: every finished run under ``runs/``, its ETA against the wall time it
really still took (``make bench-eta``, seconds, no simulation).

Each progress line of a ``log.txt`` (``[ wall s] ... | pct % | ETA ...``, :class:`runfolder.progress.ProgressLog`)
is read back.  For the lines nearest 10, 25, 50, 75 and 90 % done, ``eta_over_actual`` is the ETA printed there
divided by the wall time from that line to the run's last line.  Only single-segment runs are used (a resumed
run's log restarts its clock).  Writes ``docs/validation/eta_accuracy.csv`` and a section.
"""

from __future__ import annotations

import math
import os
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from campaigns.plans import Record
from campaigns.sections import SECTIONS, md_table, write_section
from disintegration.macro import StopRule, disintegration_end_s, expected_end_s, remaining_wall_s, stop_measure_series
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
MAX_REPLAY_CSV = SECTIONS / "eta_replay_max.csv"
BREAK_UP_REPLAY_CSV = SECTIONS / "eta_replay_break_up.csv"
BREAK_UP_LEAD = 'Break-up runs (`stop = "disintegrated"`)'


KEPT = " Kept from the committed section: those runs are not on this machine."


def kept_break_up_text(old_section: Path, break_up: pd.DataFrame) -> str | None:
    """The committed break-up sentence, where this machine has neither those runs nor their CSV (the replay was
    first written before its rows were kept in one); ``None`` where the replay itself can be used."""
    if not break_up.empty or not old_section.exists():
        return None
    for line in old_section.read_text().splitlines():
        if line.startswith(BREAK_UP_LEAD):
            return (
                line.split(KEPT)[0].replace(" finished ones here (", " finished ones of its last run (") + KEPT + "\n"
            )
    return None


def kept_replay(path: Path, fresh: pd.DataFrame) -> pd.DataFrame:
    """A replay's rows: written to ``path`` when this machine has its runs, else the committed ones there."""
    if not fresh.empty:
        write_csv(path, fresh)
        return fresh
    return pd.read_csv(path) if path.exists() else fresh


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


def finished_series(root: Path, stop: str):
    """``(run, manifest, time series)`` of every finished disintegration under ``root`` whose stop rule is
    ``stop``; ``run`` is its folder relative to ``root``."""
    for log in logs(root):
        man = finished_manifest(log.parent)
        if not man or man.get("kind") != "disintegration" or (man.get("parameters") or {}).get("stop") != stop:
            continue
        if (log.parent / "timeseries.csv").exists():
            yield str(log.parent.relative_to(root)), man, pd.read_csv(log.parent / "timeseries.csv")


def break_up_replay(root: Path = PROJECT_ROOT / "runs") -> pd.DataFrame:
    """The expected end of every finished ``stop = "disintegrated"`` run under ``root``, replayed from its time series
    at 25, 50, 75 and 90 % of its physical time: the physical time still to go that ``end_time`` (the estimate
    before) and :func:`disintegration.macro.disintegration_end_s` (since) predicted, over what was really left.
    Unlike the ETA rows this needs no log of the new estimator: the estimate is a function of the series."""
    rows = []
    for run, man, ts in finished_series(root, "disintegrated"):
        par = man["parameters"]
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
                    "run": run,
                    "mark_pct": round(100 * q),
                    "end_time_over_actual": round((par["end_time"] - t[k]) / left, 3),
                    "estimate_over_actual": round((new - t[k]) / left, 3),
                }
            )
    return pd.DataFrame(rows, columns=["run", "mark_pct", "end_time_over_actual", "estimate_over_actual"])


MAX_REPLAY_MARKS = (0.1, 0.25, 0.5, 0.75, 0.9)
MAX_REPLAY_COLUMNS = ["run", "mark_pct", "front_through", "before_over_actual", "since_over_actual"]


def max_replay(root: Path = PROJECT_ROOT / "runs") -> pd.DataFrame:
    """The ETA of every finished quasi-static ``stop = "max"`` run under ``root``, replayed from its time series at
    10, 25, 50, 75 and 90 % of its wall time: what :func:`disintegration.macro.remaining_wall_s` gives with every
    step left at ``dt_max`` (before) and with the steps kept at their recent length until the front has wetted
    every particle (since), over the wall time the run really still took.

    The replay uses what the driver had at that update: the stop rule fed with the series so far
    (:func:`~disintegration.macro.expected_end_s`, one swelling time as the manifest's ``stop_min_hold_s``; the
    front's arrival at the dry height), the wall time and physical time over the last :data:`REPLAY_WINDOW`
    updates, and the time the front reaches the tablet's height at that update (the driver's ``_t_through``; now,
    once every particle is wet).  Those arrivals are read off the finished series: the power law's within one
    step, but for the model front they are known here in advance, where the driver extrapolates them.  Resumed
    runs count (the series' ``wall_s`` adds up the segments) unless their wall time goes backwards."""
    rows = []
    for run, man, ts in finished_series(root, "max"):
        par, res = man["parameters"], man["results"]
        wall, time = ts["wall_s"].to_numpy(float), ts["time_s"].to_numpy(float)
        if (
            par.get("scheme", "quasistatic") != "quasistatic"
            or len(ts) <= 2 * REPLAY_WINDOW
            or (np.diff(wall) < 0).any()
        ):
            continue
        depth, height = ts["front_depth_m"].to_numpy(float), ts["tablet_height_m"].to_numpy(float)
        wet = ts["wetted_fraction"].to_numpy(float) >= 0.999
        h0 = float(res.get("h0_m") or height[0])
        at_h0 = depth >= h0 * (1.0 - 1e-9)
        through = at_h0 | wet  # the stop rule's front_done
        t_bottom = float(time[np.argmax(at_h0)]) if at_h0.any() else math.nan
        swell, dt_max = float(res.get("stop_min_hold_s") or 0.0), par.get("dt_max", 0.1)
        measure = res.get("stop_measure") or par.get("stop_measure", "front_face")
        t_s, s_s = stop_measure_series(ts.to_dict("records"), measure)
        rule, fed = StopRule(par.get("stop_hold", 0.5), par.get("stop_rel_tol", 0.01), swell), 0
        for q in MAX_REPLAY_MARKS:
            k = int(np.searchsorted(wall, q * wall[-1]))
            left = wall[-1] - wall[k] if k < len(wall) else 0.0
            if k < REPLAY_WINDOW or not left > 0:
                continue
            for j in range(fed, k + 1):  # the rule as the driver had it after update k
                rule.update(t_s[j], s_s[j], bool(through[j]))
            fed = k + 1
            t_end = expected_end_s(par["end_time"], t_bottom, swell, rule)
            per = (wall[k] - wall[k - REPLAY_WINDOW]) / REPLAY_WINDOW
            step = (time[k] - time[k - REPLAY_WINDOW]) / REPLAY_WINDOW
            reach = depth >= max(height[k], h0) * (1.0 - 1e-9)
            t_through = time[k] if wet[k] else float(time[np.argmax(reach)]) if reach.any() else time[-1]
            before = remaining_wall_s(time[k], t_end, dt_max, per)
            since = remaining_wall_s(time[k], t_end, dt_max, per, t_through, step)
            rows.append(
                {
                    "run": run,
                    "mark_pct": round(100 * q),
                    "front_through": bool(through[k]),
                    "before_over_actual": round(before / left, 3),
                    "since_over_actual": round(since / left, 3),
                }
            )
    return pd.DataFrame(rows, columns=MAX_REPLAY_COLUMNS)


def max_replay_text(df: pd.DataFrame, here: bool = True) -> str:
    """The max-stop replay's medians and ranges per mark in a sentence (empty without such runs); ``here``: the
    runs are on this machine (else the rows are the committed ones)."""
    if df.empty:
        return ""
    g = df.groupby("mark_pct")

    def at(col):
        return ", ".join(
            f"{m} %: {r['median']:.2f} ({r['min']:.2f}-{r['max']:.2f})"
            for m, r in g[col].agg(["median", "min", "max"]).iterrows()
        )

    return (
        f'Runs that stop at the swelling maximum (`stop = "max"`, quasi-static), their ETA replayed from the time '
        f"series of the {df['run'].nunique()} finished ones {'here' if here else 'of its last run'} (ETA over the "
        "wall time then really left; median "
        "and range; `make bench-eta` writes them to `docs/validation/eta_replay_max.csv`). Every step left counted "
        f"at `dt_max` (before): {at('before_over_actual')}. Steps kept at their recent length until the front has "
        f"wetted every particle, at the bottom of the swollen tablet (since): {at('since_over_actual')}. The model "
        "front's arrival is taken from the finished series here, where the driver extrapolates it.\n"
    )


def replay_text(df: pd.DataFrame) -> str:
    """The replay's medians per mark in a sentence (empty without break-up runs)."""
    if df.empty:
        return ""
    med = df.groupby("mark_pct")[["end_time_over_actual", "estimate_over_actual"]].median()
    marks = ", ".join(f"{m} %: {r.end_time_over_actual:.2f} -> {r.estimate_over_actual:.2f}" for m, r in med.iterrows())
    return (
        BREAK_UP_LEAD + ", their expected end replayed from the time series of the "
        f"{df['run'].nunique()} finished ones here (physical time still to go as predicted, over what was left; "
        f"median): counting to `end_time` (before) -> the largest fragment's recent fall (since) at {marks}.\n"
    )


def section(
    df: pd.DataFrame,
    record: Record | None = None,
    replay: pd.DataFrame | None = None,
    max_rows: pd.DataFrame | None = None,
    break_up_text: str | None = None,
    max_here: bool = True,
) -> str:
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
    replays = [break_up_text or replay_text(replay if replay is not None else pd.DataFrame())]
    replays.append(max_replay_text(max_rows if max_rows is not None else pd.DataFrame(), max_here))
    return "\n".join([head, *kept, table_md, "", *[r for r in replays if r]])


def main(argv=None) -> int:
    record = Record(CSV, ("run", "mark_pct"), measured="eta_over_actual")
    df = table(record=record)
    write_csv(CSV, df)
    fresh = max_replay()
    max_rows = kept_replay(MAX_REPLAY_CSV, fresh)
    break_up = kept_replay(BREAK_UP_REPLAY_CSV, break_up_replay())
    old_text = kept_break_up_text(SECTIONS / "eta_accuracy.md", break_up)
    text = section(df, record, break_up, max_rows, old_text, max_here=not fresh.empty)
    print(f"wrote {write_section('eta_accuracy', text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
