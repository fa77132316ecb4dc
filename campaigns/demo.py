"""End-to-end demo (``make demo``): compact a small tablet, let it take up water and swell, analyse, report.

1. Compaction (``yade_scripts/compact.py``): PH101 with 5 % CCS at the thesis's
   162 MPa (Table 5.3, sum convention), 400 spheres in a die of radius
   0.40 mm, so the tablet is about 0.2 mm thick (diameter / thickness about 4,
   like the thesis's 10 x 2 mm tablets).  Its porosity depends on where it is
   measured, because two to three particle layers are mostly surface: 20.7 %
   in the thesis's voxel box (shrunk by 0.5 D50 here), 16.3 % in the thesis's
   central cuboid (0.7 of the diameter, 0.8 of the thickness; 17.6 % as the
   report computes it at t = 0, from the reference surface), 11.0 % in the
   core (a 0.35-diameter square, +-30 um about the mid-plane), against 13.5,
   13.9 and 12.4 % for the 3,816-sphere validation compact of the same
   formulation (measured on the compaction snapshots, 3 um voxels).  Pressing
   harder to bring the box reading to 15 % (295 MPa:
   15.1 %) leaves the core at 4.5 %, far denser than the thesis's tablet, so
   the demo keeps the thesis's pressure and reports the cuboid value too.
   (The issue asked for a few thousand particles.  A 2,000-sphere version of
   this tablet (die radius 0.89 mm) took 5.4 min on 2 threads at this VM's
   faster speed, which varies by up to 2x, so about 11 min at its slower one
   (its higher voxel-box porosity, 20.0 % against 15.1 % at 295 MPa, is its
   box's larger share outside the tablet, 16 % against 11 %);
   the reduced-scale validation runs of 3,100-4,000 spheres took 25-135 min
   to their stop.  So the default stays at 400 spheres; README.md has the
   latest measured time.)
2. Disintegration (``yade_scripts/disintegrate.py``): the chapter-6 model
   front (Eq. 6.1-6.4, z of Table 6.4) on the pore cells of the packing,
   quasi-static scheme, until the swelling maximum has passed (stop rule of
   ``disintegration.macro.StopRule``) or 40 s of physical time.
3. Analysis and ``report.html`` (``analysis.report``), then a summary on stdout.

Each stage is skipped when its run folder is complete and resumed from its
checkpoint when it was interrupted, so ``make demo`` can be re-run at will.
Run: ``python -m campaigns.demo --out runs/demo``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import pandas as pd

from launch.process import interrupt_on_signals, run_script
from runfolder.manifest import load_manifest

# 5 % w/w CCS as numbers of spheres: 0.05/0.95 (79/54)^3 (1561/1403) = 0.18 CCS per PH101 sphere
COMPACTION = dict(
    formulation="PH101_CCS5",
    n_particles={"PH101": 338, "CCS": 62},
    die_radius=0.40e-3,
    curve_voxel_resolution=0,
    voxel_box_shrink_d50=0.5,
    seed=1,
)
# the default (converged) quasi-static scheme until the swelling maximum has passed (at most 40 s of physical time)
DISINTEGRATION = dict(
    liquid_mode="model", scheme="quasistatic", stop="max", end_time=40.0, snapshot_interval=2.0, voxel_resolution=60
)


def _stage(name, script, params, out: Path, job: Path, threads: int) -> dict:
    man_path = out / "manifest.json"
    if man_path.exists():
        print(f"== {name}: complete in {out} (skipped)")
    else:
        resume = (out / "checkpoint").exists()
        print(
            f"== {name}: running {script}{' (resuming)' if resume else ''}; progress in {out / 'log.txt'}", flush=True
        )
        t0 = time.time()
        res = run_script(script, dict(params, out=str(out), **({"resume": 1} if resume else {})), job, threads=threads)
        if res.returncode != 0:
            tail = res.stdout_path.read_text()[-2000:]
            raise SystemExit(f"{name} failed (exit {res.returncode}); see {res.stdout_path}\n{tail}")
        print(f"   done in {time.time() - t0:.0f} s")
    return load_manifest(out, required=True)


def run(out: Path, threads: int = 1) -> dict:
    out = out.resolve()
    comp_dir, dis_dir = out / "compact", out / "disintegrate"
    comp = _stage("compaction", "compact.py", COMPACTION, comp_dir, out / "jobs" / "compact", threads)
    dis = _stage(
        "disintegration",
        "disintegrate.py",
        dict(DISINTEGRATION, state=str(comp_dir)),
        dis_dir,
        out / "jobs" / "disintegrate",
        threads,
    )
    print("== analysis and report", flush=True)
    from analysis.report import build_report

    report = build_report([dis_dir])
    r = dis["results"]
    cuboid = dis_dir / "analysis" / "cuboid_porosity.csv"
    eps_cuboid = float(pd.read_csv(cuboid)["porosity_cuboid"].iloc[0]) if cuboid.exists() else math.nan
    summary = {
        "formulation": COMPACTION["formulation"],
        "particles": sum(comp["results"]["particles"].values()),
        "porosity_voxel_compact": comp["results"]["porosity_voxel_final"],
        "porosity_cuboid_t0": eps_cuboid,
        "eps0": r["eps0"],
        "t_max_s": r["t_max_s"],
        "t_star_max": r["t_star_max"],
        "released_fraction_final": r["released_fraction_final"],
        "report": str(report),
    }
    print(
        f"\n{summary['formulation']}: {summary['particles']} particles, compact porosity "
        f"{100 * summary['porosity_voxel_compact']:.1f} % in the thesis's voxel box, {100 * r['eps0']:.1f} % inside "
        f"the tablet (the front's eps0), {100 * eps_cuboid:.1f} % in the thesis's central cuboid (a tablet this thin "
        "is mostly surface), "
        + (
            f"swelling maximum at t = {r['t_max_s']:.2f} s (T*_max = {r['t_star_max']:.4f})"
            if r["stop_reason"] == "swelling maximum passed"
            else f"swelling still rising at the end time {r['t_max_s']:.2f} s (T* = {r['t_star_max']:.4f}; T*_max not "
            "reached)"
        )
        + f", released {100 * r['released_fraction_final']:.1f} %\nfiles: {comp_dir}, {dis_dir}\nreport: {report}"
    )
    return summary


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(prog="python -m campaigns.demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/demo"))
    ap.add_argument(
        "--threads",
        type=int,
        default=1,
        help="OpenMP threads per YADE process (default 1: a second thread gave only 1.15x on 3,456 spheres, and "
        "with the other core busy the demo disintegration ran 5.6x slower on 2 threads than on 1: 488 s against "
        "87 s to t = 1.04 s)",
    )
    args = ap.parse_args(argv)
    run(args.out, args.threads)
    return 0


if __name__ == "__main__":
    sys.exit(main())
