"""Benchmark: wall time of the default compaction at full thesis scale, one formulation at a time on 2 threads.

``make bench-compaction-scale`` compacts each Table 5.3 formulation at thesis scale
(Table 5.4's particle counts, die radius 1 mm) with the default schedule and
``threads`` YADE threads, one run after another so each has the machine, and
writes ``docs/validation/compaction_scale.csv`` (``formulation, particles,
dem_steps, wall_s, threads, porosity_voxel_pct, max_inertial_number``) with the
15-minute target of issue 3 beside it.  Finished runs with the same parameters
are reused (``--rerun`` to run again); ``--only`` picks formulations.  A
benchmark, not a test: about 10 minutes per formulation here.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

import params
from analysis.outputs import PROJECT_ROOT, write_csv
from analysis.yade_runner import run_script
from benchmarks.compaction import reusable

TARGET_S = 15 * 60


def run(workdir: Path, formulations, threads: int, rerun: bool) -> pd.DataFrame:
    rows = []
    for name in formulations:
        out = workdir / name
        job = {"formulation": name, "scale": 1.0, "threads": threads, "out": str(out)}
        man = None if rerun else reusable(out, job)
        if man is None:
            res = run_script("compact.py", job, workdir / f"{name}.job", threads=threads)
            if res.returncode != 0:
                raise RuntimeError(f"{name} failed (exit {res.returncode}); see {res.stdout_path}")
            man = json.loads((out / "manifest.json").read_text())
        r = man["results"]
        rows.append(
            {
                "formulation": name,
                "particles": int(sum(r["particles"].values())),
                "dem_steps": man["dem_steps"],
                "wall_s": round(man["wall_s"], 1),
                "threads": r.get("threads", threads),
                "porosity_voxel_pct": round(100 * r["porosity_voxel_final"], 2),
                "max_inertial_number": round(r["max_inertial_number_loading"], 5),
                "under_15_min": man["wall_s"] < TARGET_S,
                "git_commit": man["git_commit"][:12],
            }
        )
        print(f"{name}: {rows[-1]['particles']} spheres, {rows[-1]['dem_steps']} steps, {rows[-1]['wall_s']:.0f} s", flush=True)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.compaction_scale")
    ap.add_argument("--workdir", type=Path, default=PROJECT_ROOT / "runs" / "bench_compaction_scale")
    ap.add_argument("--only", nargs="*", default=None, help="formulations (default: all of Table 5.3)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rerun", action="store_true")
    args = ap.parse_args(argv)
    names = args.only or list(params.load_formulations())
    df = run(args.workdir, names, args.threads, args.rerun)
    path = PROJECT_ROOT / "docs" / "validation" / "compaction_scale.csv"
    if path.exists() and args.only:  # keep the rows of formulations not run this time
        old = pd.read_csv(path)
        df = pd.concat([old[~old.formulation.isin(df.formulation)], df], ignore_index=True)
    write_csv(path, df)
    print(df.to_string(index=False))
    print(f"target: each under {TARGET_S / 60:.0f} min on {args.threads} threads; {int(df.under_15_min.sum())} of {len(df)} are")
    return 0


if __name__ == "__main__":
    sys.exit(main())
