"""Benchmark: the default (fast) compaction schedule against the thesis's on the same small packing.

``make bench-compaction`` runs both with the same seed, particles and die
(identical loose fill), side by side in one invocation, and prints DEM steps,
wall time, final porosity and the ratios; it writes
``docs/validation/compaction_bench.csv`` (``schedule, dem_steps, wall_s,
final_porosity_pct``).  The two YADE processes run concurrently on the two
cores.  This is a benchmark, not a test: the thesis schedule's 5.5 million
steps at dt = 1e-8 s take about 1.5 h here, the default about 15 s.

A finished thesis-schedule run in the work folder whose recorded parameters
equal the ones it would be run with now is reused (it does not depend on the
default schedule's settings), and the output says so with the commit it ran
at; ``--rerun`` runs it again.  Both final tablets are then measured by the
same code from their saved states (``yade_scripts/measure_compact.py``): the
porosity of the tablet's largest contact group, so that a sphere knocked off
at ejection does not widen the measuring box.  The porosity each run recorded
itself and the in-die porosity after unloading are printed beside it.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd

from compaction.config import validate
from launch.process import interrupt_on_signals, run_script
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import load_manifest

PACKING = {
    "formulation": "PH101_e15",
    "n_particles": {"PH101": 400},
    "die_radius": 0.35e-3,
    "seed": 11,
    "voxel_box_shrink_d50": 0.5,
}


def reusable(out: Path, job: dict) -> dict | None:
    """The manifest of a finished run in ``out`` whose parameters are those ``job`` validates to, else None.

    Parameters the old run did not know (added since) are not compared: they did not exist when it ran.
    """
    path = out / "manifest.json"
    if not path.exists():
        return None
    man = json.loads(path.read_text())
    want = validate({k: v for k, v in job.items()}).as_dict()
    have = man["parameters"]
    same = all(have[k] == v for k, v in want.items() if k in have and k != "out")
    return man if same else None


def run(workdir: Path, n_particles: int, rerun: bool = False) -> pd.DataFrame:
    packing = dict(PACKING, n_particles={"PH101": n_particles})
    jobs = {
        "thesis": dict(packing, schedule="thesis", out=str(workdir / "thesis"), record_every=100000, check_every=500),
        "default": dict(packing, out=str(workdir / "default")),
    }
    reused = {}
    if not rerun:
        man = reusable(workdir / "thesis", jobs["thesis"])
        if man is not None:
            reused["thesis"] = man
            print(
                f"thesis schedule: reusing the finished run in {workdir / 'thesis'} (commit {man['git_commit'][:12]}, "
                "same parameters)"
            )
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {
            name: pool.submit(run_script, "compact.py", dict(p, overwrite=1), workdir / name)
            for name, p in jobs.items()
            if name not in reused
        }
        results = {name: f.result() for name, f in futures.items()}
    for name, res in results.items():
        if res.returncode != 0:
            raise RuntimeError(f"{name} run failed (exit {res.returncode}); see {res.stdout_path}")
    # both tablets measured by the same (current) code from their saved states
    for name in jobs:
        res = run_script("measure_compact.py", {"run": jobs[name]["out"]}, workdir / f"{name}_measure")
        if res.returncode != 0:
            raise RuntimeError(f"measuring {name} failed (exit {res.returncode}); see {res.stdout_path}")
    rows = []
    for name in jobs:
        man = load_manifest(Path(jobs[name]["out"]), required=True)
        remeasured = json.loads((Path(jobs[name]["out"]) / "remeasure.json").read_text())
        rows.append(
            {
                "schedule": name,
                "dem_steps": man["dem_steps"],
                "wall_s": round(man["wall_s"], 1),
                "final_porosity_pct": round(100 * remeasured["porosity_voxel"], 2),
                "final_porosity_cylinder_pct": round(100 * remeasured["porosity_cylinder"], 2),
                "detached_spheres": remeasured["detached_spheres"],
                "as_run_porosity_pct": round(100 * man["results"]["porosity_voxel_final"], 2),
                "in_die_porosity_pct": round(100 * man["results"]["porosity_voxel_in_die"], 2),
                "particles": n_particles,
                "load_speed_m_s": man["parameters"]["load_speed"],
                "max_inertial_number_loading": round(man["results"]["max_inertial_number_loading"], 5),
                "git_commit": man["git_commit"][:12],
                "reused": name in reused,
            }
        )
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(prog="python -m benchmarks.compaction")
    ap.add_argument("--workdir", type=Path, default=PROJECT_ROOT / "runs" / "bench_compaction")
    ap.add_argument("--particles", type=int, default=400)
    ap.add_argument(
        "--rerun", action="store_true", help="run the thesis schedule again even if a matching finished run exists"
    )
    args = ap.parse_args(argv)
    df = run(args.workdir, args.particles, args.rerun)
    write_csv(
        PROJECT_ROOT / "docs" / "validation" / "compaction_bench.csv",
        df[["schedule", "dem_steps", "wall_s", "final_porosity_pct"]],
    )
    t, d = df.set_index("schedule").loc["thesis"], df.set_index("schedule").loc["default"]
    print(df.to_string(index=False))
    print(
        f"\nDEM steps: thesis / default = {t.dem_steps / d.dem_steps:.1f}x;  wall time ratio {t.wall_s / d.wall_s:.1f}x"
    )
    print(
        f"final voxel porosity: default - thesis = {d.final_porosity_pct - t.final_porosity_pct:+.2f} percentage points"
    )
    print(
        f"in the die after unloading: default - thesis = {d.in_die_porosity_pct - t.in_die_porosity_pct:+.2f} "
        "percentage points"
    )
    print(
        f"({args.particles} PH101 spheres, die radius {PACKING['die_radius'] * 1e3} mm, voxel box shrunk by 0.5 D50; "
        f"runs in {args.workdir})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
