"""Benchmark: cost and memory of a disintegration at thesis scale against the reduced validation scale.

``make bench-disintegration-scale`` swells two compacts of PH101 15 % from
``make validate-compaction`` - the full-scale one (Table 5.4's particle
counts, about 10,000 spheres) and the reduced-scale one (0.33 of the counts,
about 3,400) - over the same short physical window with the default
quasi-static scheme and the power-law front, one after the other and each on
``--threads`` YADE threads, and writes
``docs/validation/disintegration_scale.csv``:

``run, particles, threads, physical_time_s, updates, dem_steps, wall_s,
steps_per_s, particle_steps_per_s, peak_rss_mb``

plus the ratios full / reduced measured side by side.  The issue's target is
a thesis-scale run to T*_max in under 45 min on 2 cores with peak memory
under 2 GB.  Peak memory is measured here.  The time to T*_max is not (that
run takes hours here); the benchmark prints a *projection*, labelled as one:
the DEM steps of the finished thesis-scale validation run, or before it has
finished those of the reduced-scale run scaled by the measured full/reduced
ratio of steps per window (both tablets have the same height, so the front
needs the same physical time and the same number of macro steps), divided
by the measured full-scale steps per second (:func:`projection_to_t_max`).
With the finished thesis-scale run the projection is given twice: to T*_max
(the DEM steps the run had taken when it reached its maximum) and to its stop
(the stop rule then waits until the front is through and the maximum is
confirmed, which at thesis scale is more than half of the run).  The speed of
this virtual machine varies from day to day (the same window has run at 2x
different speeds with the same code), so each window's date is in the table
and the projection uses the speed measured with it.

A benchmark, not a test: a few minutes.  Finished windows with the same
parameters are reused (``--rerun`` to run again).  ``--to-t-max`` also
*measures* the thesis-scale run up to the finished validation run's t_max
(``stop = "end_time"`` there, on ``--threads``): its wall time and peak
memory, beside the projection (30-60 min here).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path

import pandas as pd

from benchmarks.schemes import current_revision
from campaigns.sections import SECTIONS, md_table, write_section
from campaigns.validation import COMPACTION_REDUCED_SCALE
from launch.process import interrupt_on_signals, run_script
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import load_manifest

TARGET_S = 45 * 60
TARGET_MB = 2048
FORMULATION = "PH101_e15"


def _window(name: str, state: Path, workdir: Path, window: float, threads: int, rerun: bool) -> dict:
    out = workdir / name
    p = dict(
        state=str(state),
        out=str(out),
        liquid_mode="power_law",
        end_time=window,
        stop="end_time",
        snapshot_interval=0.0,
        vtk=False,
        threads=threads,
    )
    stale = (
        not (out / "manifest.json").exists() or load_manifest(out, required=True)["parameters"]["end_time"] != window
    )
    if out.exists() and (rerun or stale or not current_revision(out, p)):  # older scheme numerics run again
        shutil.rmtree(out)
    if not (out / "manifest.json").exists():
        res = run_script("disintegrate.py", p, workdir / f"{name}.job", threads=threads)
        if res.returncode != 0:
            raise RuntimeError(f"{name} failed (exit {res.returncode}); see {res.stdout_path}")
    man = load_manifest(out, required=True)
    r = man["results"]
    n = int(sum(r["particles"].values()))
    return {
        "run": name,
        "particles": n,
        "threads": r["threads"],
        "physical_time_s": window,
        "updates": r["updates"],
        "dem_steps": man["dem_steps"],
        "wall_s": round(man["wall_s"], 1),
        "steps_per_s": round(man["dem_steps"] / man["wall_s"], 2),
        "particle_steps_per_s": round(n * man["dem_steps"] / man["wall_s"]),
        "peak_rss_mb": round(r["peak_rss_mb"]),
        "git_commit": man["git_commit"][:12],
        "measured_utc": str(man.get("created_utc", ""))[:16],
    }


def run(
    compaction_dir: Path,
    validation_dir: Path,
    workdir: Path,
    window: float,
    threads: int,
    rerun: bool,
    to_t_max: bool = False,
):
    reduced_state = compaction_dir / f"{FORMULATION}_scale{COMPACTION_REDUCED_SCALE}"
    full_state = compaction_dir / f"{FORMULATION}_full"
    for s in (reduced_state, full_state):
        if not (s / "manifest.json").exists():
            raise SystemExit(f"{s}: no finished compaction; run `make validate-compaction` first")
    rows = [
        _window("reduced", reduced_state, workdir, window, threads, rerun),
        _window("full", full_state, workdir, window, threads, rerun),
    ]
    t_max = measured_t_max(validation_dir)
    if to_t_max and t_max is None:
        raise SystemExit(f"--to-t-max: no finished thesis-scale validation run in {validation_dir} to take t_max from")
    if t_max is not None and (to_t_max or (workdir / "full_to_t_max" / "manifest.json").exists()):
        rows.append(_window("full_to_t_max", full_state, workdir, t_max, threads, rerun and to_t_max))
    df = pd.DataFrame(rows)
    red, full = rows[:2]
    ratios = {
        "particles": full["particles"] / red["particles"],
        "dem_steps": full["dem_steps"] / red["dem_steps"],
        "wall_s": full["wall_s"] / red["wall_s"],
        "peak_rss_mb": full["peak_rss_mb"] / red["peak_rss_mb"],
    }
    return df, ratios, projection_to_t_max(validation_dir, ratios, full["steps_per_s"])


def projection_to_t_max(validation_dir: Path, ratios: dict, steps_per_s: float) -> dict | None:
    """Wall time of a thesis-scale run to its stop at ``steps_per_s`` (measured at full scale on the bench's threads).

    The DEM steps are those of the finished thesis-scale validation run (``source = "full_run"``) when there
    is one; otherwise those of the reduced-scale run scaled by the measured full/reduced ratio of steps per
    window (``"reduced_run_scaled"``); None without either.  The validation run's own wall time is not used:
    its segments may have run on other thread counts beside other runs.
    """
    full_run = validation_dir / f"{FORMULATION}_power_law_full" / "manifest.json"
    ref = validation_dir / f"{FORMULATION}_power_law_scale{COMPACTION_REDUCED_SCALE}" / "manifest.json"
    to_max = None
    if full_run.exists():
        man = load_manifest(full_run.parent, required=True)
        steps, source = float(man["dem_steps"]), "full_run"
        to_max = steps_to_t_max(full_run.parent, man)
    elif ref.exists():
        man = load_manifest(ref.parent, required=True)
        steps, source = man["dem_steps"] * ratios["dem_steps"], "reduced_run_scaled"
    else:
        return None
    return {
        "source": source,
        "run_dem_steps": man["dem_steps"],
        "run_dt_safety": man["parameters"].get("dt_safety"),
        "run_wall_s": round(man["wall_s"]) if "wall_s" in man else None,
        "projected_full_dem_steps": round(steps),
        "projected_full_wall_s": round(steps / steps_per_s),
        "run_dem_steps_to_t_max": to_max,
        "projected_wall_to_t_max_s": None if to_max is None else round(to_max / steps_per_s),
    }


def measured_t_max(validation_dir: Path) -> float | None:
    """t_max [s] of the finished thesis-scale validation run, rounded up to 0.01 s (None without one)."""
    path = validation_dir / f"{FORMULATION}_power_law_full" / "manifest.json"
    if not path.exists():
        return None
    t = json.loads(path.read_text()).get("results", {}).get("t_max_s")
    return None if t is None else math.ceil(float(t) * 100) / 100


def steps_to_t_max(run: Path, man: dict) -> int | None:
    """DEM steps a finished run had taken at its maximum: those of the first update at or after ``t_max_s``
    (None without a time series or a finite ``t_max_s``)."""
    t_max = man.get("results", {}).get("t_max_s")
    ts = run / "timeseries.csv"
    if t_max is None or not ts.exists():
        return None
    df = pd.read_csv(ts, usecols=["time_s", "dem_steps"])
    at = df[df["time_s"] >= float(t_max) - 1e-9]
    return int(at["dem_steps"].iloc[0]) if len(at) else None


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(prog="python -m benchmarks.disintegration_scale")
    ap.add_argument("--compaction-dir", type=Path, default=PROJECT_ROOT / "runs" / "validation_compaction")
    ap.add_argument("--validation-dir", type=Path, default=PROJECT_ROOT / "runs" / "validation_disintegration")
    ap.add_argument("--workdir", type=Path, default=PROJECT_ROOT / "runs" / "bench_disintegration_scale")
    ap.add_argument("--window", type=float, default=0.5, help="physical time of both windows [s]")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument(
        "--to-t-max",
        action="store_true",
        help="also run the thesis-scale compact to the validation run's t_max (30-60 min)",
    )
    args = ap.parse_args(argv)
    df, ratios, projection = run(
        args.compaction_dir,
        args.validation_dir,
        args.workdir.resolve(),
        args.window,
        args.threads,
        args.rerun,
        args.to_t_max,
    )
    write_csv(SECTIONS / "disintegration_scale.csv", df)
    lines = summary_lines(df, ratios, projection)
    print(df.to_string(index=False))
    print("\n".join(lines))
    md = [
        "## Disintegration at thesis scale: cost and memory (benchmark)",
        "",
        "Generated by `make bench-disintegration-scale` (`python -m benchmarks.disintegration_scale`): PH101 15 %, "
        f"power-law front, default quasi-static scheme, the same {args.window:g} s window on the reduced- and the "
        "full-scale validation compacts, one after the other. Numbers in `docs/validation/disintegration_scale.csv`.",
        "",
        md_table(df),
        "",
        *[f"- {t}" for t in lines],
    ]
    write_section("disintegration_scale", "\n".join(md))
    return 0


def summary_lines(df: pd.DataFrame, ratios: dict, projection: dict | None) -> list[str]:
    """What the benchmark measured and, separately labelled, what it projects."""
    full = df.set_index("run").loc["full"]
    measured = df.set_index("run").loc["full_to_t_max"] if "full_to_t_max" in set(df["run"]) else None
    lines = [
        "full / reduced, measured side by side: " + ", ".join(f"{k} {v:.2f}x" for k, v in ratios.items()),
        f"peak memory at thesis scale: {full.peak_rss_mb:.0f} MB (target < {TARGET_MB} MB: "
        f"{'met' if full.peak_rss_mb < TARGET_MB else 'NOT met'})",
    ]
    if projection:
        w = projection["projected_full_wall_s"]
        verdict = f"(target < {TARGET_S / 60:.0f} min: {'would be met' if w < TARGET_S else 'NOT met'})"
        if projection["source"] == "full_run" and projection.get("projected_wall_to_t_max_s") is not None:
            wm = projection["projected_wall_to_t_max_s"]
            lines.append(
                "PROJECTION from measured parts: the thesis-scale validation run had taken "
                f"{projection['run_dem_steps_to_t_max']} DEM steps when it reached T*_max and "
                f"{projection['run_dem_steps']} at its stop (the stop rule waits for the front to get through and for "
                f"the maximum to be confirmed; its own wall time, {projection['run_wall_s'] / 60:.0f} min, was spent "
                f"partly on other thread counts beside other runs); at the {full.steps_per_s:.1f} steps/s measured "
                f"here on {full.measured_utc[:10]} (DEM steps per wall second, the driver's own work included) that "
                f"is {wm / 60:.0f} min to T*_max (target < {TARGET_S / 60:.0f} min: "
                f"{'would be met' if wm < TARGET_S else 'NOT met'}) and {w / 60:.0f} min to the stop "
                f"{verdict.replace('target', 'same target')}"
            )
        elif projection["source"] == "full_run":
            lines.append(
                f"PROJECTION from measured parts: the thesis-scale validation run took {projection['run_dem_steps']} "
                f"DEM steps to its stop (its own wall time, {projection['run_wall_s'] / 60:.0f} min, was spent partly "
                f"on other thread counts beside other runs); at the {full.steps_per_s:.1f} steps/s measured here (DEM "
                f"steps per wall second, the driver's own work included) that is {w / 60:.0f} min {verdict}"
            )
        else:
            lines.append(
                "PROJECTION (not a measurement): the reduced-scale validation run needed "
                f"{projection['run_dem_steps']} DEM steps (dt_safety {projection['run_dt_safety']}); scaled by the "
                f"window ratio, thesis scale needs about {projection['projected_full_dem_steps']} steps, {w / 60:.0f} "
                f"min at the measured {full.steps_per_s:.1f} steps/s {verdict}"
            )
    else:
        lines.append(
            "no finished reduced-scale validation run of PH101 15 % (power law) to project from: "
            "`make validate-disintegration ONLY=PH101_e15_power_law`"
        )
    if measured is not None:
        w = float(measured.wall_s)
        lines.append(
            f"MEASURED: the thesis-scale compact ({measured.particles} spheres) run to t = "
            f"{measured.physical_time_s:g} s, the validation run's t_max, on {measured.threads} threads on "
            f"{measured.measured_utc[:10]}: {measured.dem_steps} DEM steps, {w / 60:.0f} min wall "
            f"({measured.steps_per_s:.1f} steps/s), peak memory {measured.peak_rss_mb:.0f} MB (targets < "
            f"{TARGET_S / 60:.0f} min: {'met' if w < TARGET_S else 'NOT met'}; < {TARGET_MB} MB: "
            f"{'met' if measured.peak_rss_mb < TARGET_MB else 'NOT met'}). Confirming the maximum takes the stop "
            "rule's further wait (the projection to the stop above)"
        )
    return lines


if __name__ == "__main__":
    sys.exit(main())
