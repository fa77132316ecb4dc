"""Benchmark of the pore-structure analysis at thesis scale, and the voxel-size convergence check.

``make bench-analysis`` (``python -m benchmarks.analysis``):

1. builds a synthetic disintegration run at thesis scale (``testdata/synthetic_run.py``: ~11,000
   spheres of mean radius 38 um, jittered FCC, in a cylinder of radius 1 mm and height 1 mm;
   Delaunay cells; 5 snapshots), runs the full analysis (:func:`analysis.run_analysis.analyse_run`:
   cuboid voxel image, maps and profiles at every snapshot, PSDs, pore matching, fragments) and then
   the whole report (:func:`analysis.report.build_report`: the analysis again, 14 figures, HTML), at
   the default voxel size; prints wall times and the peak memory (``ru_maxrss`` of the process, and
   tracemalloc's peak of the Python/numpy allocations); writes ``docs/validation/analysis_bench.csv``.
   Targets (issue 5): under 4 GB and under 5 minutes;
2. afterwards (so it does not inflate the measured peak), the convergence check behind
   ``DEFAULT_VOXEL_SIZE``: porosity of the central cuboid at voxel sizes from 1 to 10 um on the
   benchmark's t = 0 packing and, when present, on the thesis-scale PH101 15 % compact of
   ``make validate-compaction`` (``runs/validation_compaction/PH101_e15_full``); writes
   ``docs/validation/voxel_convergence.csv``; both results go into the ``analysis`` section of
   ``docs/validation.md`` (``docs/validation/analysis.md``).

A benchmark, not a test (a few minutes on one core).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import report, run_analysis
from campaigns.sections import write_section
from measures import voxels
from runfolder import runs
from runfolder.files import PROJECT_ROOT, write_csv
from testdata.synthetic_run import SyntheticSpec, write_disintegration_run

VALIDATION = PROJECT_ROOT / "docs" / "validation"
THESIS_SPEC = SyntheticSpec(
    tablet_radius=1e-3,
    height=1e-3,
    r_mean=38e-6,
    overlap=0.08,
    cells="delaunay",
    n_rows=21,
    snapshot_every=5,
    peak_row=10,
    rel_start_row=5,
    rel_end_row=20,
    s_max=60e-6,
)
CONVERGENCE_SIZES = (1e-6, 1.5e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6, 8e-6, 10e-6)
COMPACT = PROJECT_ROOT / "runs" / "validation_compaction" / "PH101_e15_full"
TOLERANCE_PP = 0.25


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far [MB] (Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench(workdir: Path, voxel_size: float) -> pd.DataFrame:
    t0 = time.perf_counter()
    run = write_disintegration_run(workdir / "thesis_scale", THESIS_SPEC)
    t_build = time.perf_counter() - t0
    snap = runs.load_snapshot(runs.snapshot_index(run.path)["path"].iloc[0])
    n_cells = len(snap["cell_radius_m"])
    tracemalloc.start()
    t0 = time.perf_counter()
    res = run_analysis.analyse_run(run.path, run_analysis.AnalysisOptions(voxel_size=voxel_size))
    t_analysis = time.perf_counter() - t0
    traced_analysis = tracemalloc.get_traced_memory()[1] / 2**20
    rss_analysis = peak_rss_mb()
    tracemalloc.reset_peak()
    t0 = time.perf_counter()
    report.build_report([run.path], options=run_analysis.AnalysisOptions(voxel_size=voxel_size))
    t_report = time.perf_counter() - t0
    traced_report = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    shape = res.maps["t0"]["x"][0].shape[:1] + res.maps["t0"]["y"][0].shape[:1] + res.maps["t0"]["x"][0].shape[1:]
    common = {
        "load_avg_1min": round(os.getloadavg()[0], 2),  # other jobs on the machine inflate the wall times
        "particles": run.n_particles,
        "cells_per_snapshot": n_cells,
        "snapshots": len(run.snapshot_times),
        "voxel_size_um": voxel_size * 1e6,
        "cuboid_voxels": int(np.prod(shape)),
    }
    rows = [
        {
            "stage": "build synthetic run (not timed against the target)",
            **common,
            "wall_s": t_build,
            "peak_rss_MB": np.nan,
            "peak_traced_MB": np.nan,
        },
        {
            "stage": "analyse_run (all snapshots)",
            **common,
            "wall_s": t_analysis,
            "peak_rss_MB": rss_analysis,
            "peak_traced_MB": traced_analysis,
        },
        {
            "stage": "build_report (analysis + 14 figures + HTML)",
            **common,
            "wall_s": t_report,
            "peak_rss_MB": peak_rss_mb(),
            "peak_traced_MB": traced_report,
        },
    ]
    return pd.DataFrame(rows).round(2)


def packings(workdir: Path):
    """(name, centres, radii, lo, hi) of the cuboids of the convergence check."""
    idx = runs.snapshot_index(workdir / "thesis_scale")
    out = []
    if len(idx):
        s = runs.load_snapshot(idx["path"].iloc[0])
        out.append(("synthetic FCC, 38 um, R = 1 mm", s["position_m"], s["radius_m"], s.get("z_top_m")))
    if (COMPACT / "snapshot.npz").exists():
        s = runs.load_snapshot(COMPACT / "snapshot.npz")
        out.append(("PH101 15 % compact (validate-compaction, 10344 spheres)", s["position_m"], s["radius_m"], None))
    result = []
    for name, p, r, z_top in out:
        R, H = run_analysis.initial_geometry({"position_m": p, "radius_m": r})
        lo, hi = voxels.central_cuboid(R, H, voxels.tablet_centre(p, r, z_top))
        result.append((name, p, r, lo, hi))
    return result


def convergence(workdir: Path) -> pd.DataFrame:
    tables = []
    for name, p, r, lo, hi in packings(workdir):
        t = voxels.convergence(p, r, lo, hi, CONVERGENCE_SIZES)
        t.insert(0, "packing", name)
        t.insert(1, "cuboid_um", "x".join(f"{v:.0f}" for v in (hi - lo) * 1e6))
        tables.append(t)
        print(t.to_string(index=False), flush=True)
    return pd.concat(tables, ignore_index=True)


def bench_markdown(df: pd.DataFrame) -> str:
    rep = df.iloc[-1]
    ana = df.iloc[1]
    return "\n".join(
        [
            "## Pore-structure analysis: benchmark and voxel size (issue 5)",
            "",
            "Generated by `make bench-analysis` (`python -m benchmarks.analysis`); numbers in",
            "`docs/validation/analysis_bench.csv` and `voxel_convergence.csv`.",
            "",
            f"Benchmark: a synthetic thesis-scale run ({rep.particles:,} spheres, mean radius 38 um, jittered FCC in a",
            f"cylinder of radius 1 mm and height 1 mm; {rep.cells_per_snapshot:,} Delaunay cells per snapshot; "
            f"{rep.snapshots} snapshots).",
            f"At the default voxel size ({rep.voxel_size_um:g} um, {rep.cuboid_voxels:,} voxels per cuboid image) "
            "the full analysis",
            "(`analyse_run`: voxel image, maps and z profile at every snapshot, PSDs, pore matching, fragments) took",
            f"{ana.wall_s:.0f} s ({ana.wall_s / ana.snapshots:.0f} s per snapshot), and the whole report (analysis "
            "again, 14 figures, HTML)",
            f"{rep.wall_s:.0f} s; peak resident memory",
            f"{df['peak_rss_MB'].max():.0f} MB (tracemalloc peak of Python/numpy allocations "
            f"{df['peak_traced_MB'].max():.0f} MB).",
            "Targets: under 5 minutes and 4 GB. Measured on the 2-core development machine at a 1-minute load "
            "average of",
            f"{rep.load_avg_1min:g} (other jobs running), so the wall times are upper bounds.",
            "",
        ]
    )


def convergence_markdown(table: pd.DataFrame) -> str:
    choice = {name: voxels.coarsest_converged(g, TOLERANCE_PP) for name, g in table.groupby("packing", sort=False)}
    default = min(choice.values())
    lines = [
        "### Voxel size",
        "",
        "Porosity of the central cuboid (the thesis's 1400 x 1400 x 800 um scaled with the tablet) from the",
        "PoreSpy voxel image (`measures.voxels.void_image`: centres snapped to voxel centres, radii rounded to",
        "whole voxels, a voxel is solid when its centre is inside a sphere) at voxel sizes from 1 to 10 um;",
        "`diff` is the difference from the 1 um value in percentage points. Rule: the coarsest voxel size for",
        f"which it and every finer size stay within {TOLERANCE_PP} points of 1 um, on every packing.",
        "",
        "| packing | cuboid [um] | voxel [um] | voxels | porosity [%] | diff to 1 um [pp] | time [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for _, r in table.iterrows():
        lines.append(
            f"| {r.packing} | {r.cuboid_um} | {r.voxel_size_m * 1e6:g} | {r.voxels:,} | {100 * r.porosity:.2f} | "
            f"{r.diff_to_finest_pp:+.2f} | {r.seconds:.1f} |"
        )
    lines += [
        "",
        "Coarsest converged size per packing: " + "; ".join(f"{k}: {v * 1e6:g} um" for k, v in choice.items()) + ".",
        f"Rule's choice: **{default * 1e6:g} um**; `measures.voxels.DEFAULT_VOXEL_SIZE` = "
        f"{voxels.DEFAULT_VOXEL_SIZE * 1e6:g} um"
        + (
            " (agrees)."
            if abs(default - voxels.DEFAULT_VOXEL_SIZE) < 1e-12
            else " (DIFFERS: update the default or the rule)."
        ),
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.analysis")
    ap.add_argument("--workdir", type=Path, default=PROJECT_ROOT / "runs" / "bench_analysis")
    ap.add_argument("--voxel-size", type=float, default=voxels.DEFAULT_VOXEL_SIZE)
    ap.add_argument("--skip-convergence", action="store_true")
    ap.add_argument(
        "--from-csv",
        action="store_true",
        help="only rewrite the docs section from the CSVs already in docs/validation/",
    )
    args = ap.parse_args(argv)
    if args.from_csv:
        df = pd.read_csv(VALIDATION / "analysis_bench.csv")
        args.skip_convergence = True
    else:
        df = bench(args.workdir, args.voxel_size)
        write_csv(VALIDATION / "analysis_bench.csv", df)
    print(df.to_string(index=False))
    rep = df.iloc[-1]
    ok_t, ok_m = df["wall_s"].iloc[1:].max() < 300, df["peak_rss_MB"].max() < 4096
    print(
        f"\nfull report of a {rep.particles}-particle thesis-scale run ({rep.snapshots} snapshots, "
        f"{rep.cuboid_voxels:,} voxels per cuboid at {rep.voxel_size_um:g} um): {rep.wall_s:.0f} s, peak RSS "
        f"{df['peak_rss_MB'].max():.0f} MB -> {'within' if ok_t and ok_m else 'OUTSIDE'} the 5 min / 4 GB targets",
        flush=True,
    )
    conv_csv = VALIDATION / "voxel_convergence.csv"
    if not args.skip_convergence:
        table = convergence(args.workdir)
        write_csv(conv_csv, table)
    md = bench_markdown(df)
    if conv_csv.exists():
        md += "\n" + convergence_markdown(pd.read_csv(conv_csv))
    print(md)
    print(f"wrote {write_section('analysis', md)}")
    return 0 if ok_t and ok_m else 1


if __name__ == "__main__":
    sys.exit(main())
