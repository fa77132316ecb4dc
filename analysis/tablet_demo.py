"""End-to-end demo (``make demo``): compact a small tablet, let it take up water and swell, analyse, report.

1. Compaction (``yade_scripts/compact.py``): PH101 with 5 % CCS (Table 5.3),
   400 spheres in a die of radius 0.40 mm, so the tablet is about 0.2 mm
   thick (diameter / thickness about 4, like the thesis's 10 x 2 mm tablets),
   pressed to 295 MPa (sum convention) for the thesis tablet's porosity of
   about 15 % (Table 5.3 nominal, Table 5.8 measured).  The thesis's own
   162 MPa leaves a tablet this small at 20.7 % voxel porosity: its two to
   three particle layers are mostly surface (docs/doe.md: tiny tablets are
   4-7 points more porous at the same pressure).  Measured here with this
   seed: 162 / 250 / 290 / 295 / 300 / 320 MPa give 20.7 (1 thread) / 16.5 /
   15.5 / 15.1 (1 thread) / 14.6 / 14.4 % (2 threads unless noted).  (The issue asked for a few thousand
   particles.  Measured here: YADE steps a 3,456-sphere PH101 compact at
   about 2e5 particle-steps per second on one thread (1.15x that on two),
   and the validation run of PH101 15 % at 3,414 spheres needed 134,776 DEM
   steps and 55 min to its swelling maximum; so a few thousand particles do
   not fit in 10 minutes.  With 400 spheres the disintegration to the
   maximum took 78,101 steps and 147 s on one thread in the latest measured
   run, see README.md.)
2. Disintegration (``yade_scripts/disintegrate.py``): the chapter-6 model
   front (Eq. 6.1-6.4, z of Table 6.4) on the pore cells of the packing,
   quasi-static scheme, until the swelling maximum has passed (stop rule of
   ``disintegration.macro.StopRule``) or 40 s of physical time.
3. Analysis and ``report.html`` (``analysis.report``), then a summary on stdout.

Each stage is skipped when its run folder is complete and resumed from its
checkpoint when it was interrupted, so ``make demo`` can be re-run at will.
Run: ``python -m analysis.tablet_demo --out runs/demo``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .yade_runner import run_script

# 5 % w/w CCS as numbers of spheres: 0.05/0.95 (79/54)^3 (1561/1403) = 0.18 CCS per PH101 sphere
COMPACTION = dict(formulation="PH101_CCS5", n_particles={"PH101": 338, "CCS": 62}, die_radius=0.40e-3, pressure=295e6, curve_voxel_resolution=0, voxel_box_shrink_d50=0.5, seed=1)
# the default (converged) quasi-static scheme until the swelling maximum has passed (at most 40 s of physical time)
DISINTEGRATION = dict(liquid_mode="model", scheme="quasistatic", stop="max", end_time=40.0, snapshot_interval=2.0, voxel_resolution=60)


def _stage(name, script, params, out: Path, job: Path, threads: int) -> dict:
    man_path = out / "manifest.json"
    if man_path.exists():
        print(f"== {name}: complete in {out} (skipped)")
    else:
        resume = (out / "checkpoint").exists()
        print(f"== {name}: running {script}{' (resuming)' if resume else ''}; progress in {out / 'log.txt'}", flush=True)
        t0 = time.time()
        res = run_script(script, dict(params, out=str(out), **({"resume": 1} if resume else {})), job, threads=threads)
        if res.returncode != 0:
            tail = res.stdout_path.read_text()[-2000:]
            raise SystemExit(f"{name} failed (exit {res.returncode}); see {res.stdout_path}\n{tail}")
        print(f"   done in {time.time() - t0:.0f} s")
    return json.loads(man_path.read_text())


def run(out: Path, threads: int = 1) -> dict:
    out = out.resolve()
    comp_dir, dis_dir = out / "compact", out / "disintegrate"
    comp = _stage("compaction", "compact.py", COMPACTION, comp_dir, out / "jobs" / "compact", threads)
    dis = _stage("disintegration", "disintegrate.py", dict(DISINTEGRATION, state=str(comp_dir)), dis_dir, out / "jobs" / "disintegrate", threads)
    print("== analysis and report", flush=True)
    from .report import build_report

    report = build_report([dis_dir])
    r = dis["results"]
    summary = {
        "formulation": COMPACTION["formulation"],
        "particles": sum(comp["results"]["particles"].values()),
        "porosity_voxel_compact": comp["results"]["porosity_voxel_final"],
        "eps0": r["eps0"],
        "t_max_s": r["t_max_s"],
        "t_star_max": r["t_star_max"],
        "released_fraction_final": r["released_fraction_final"],
        "report": str(report),
    }
    print(
        f"\n{summary['formulation']}: {summary['particles']} particles, compact porosity {100 * summary['porosity_voxel_compact']:.1f} % "
        f"(voxel), "
        + (
            f"swelling maximum at t = {r['t_max_s']:.2f} s (T*_max = {r['t_star_max']:.4f})"
            if r["stop_reason"] == "swelling maximum passed"
            else f"swelling still rising at the end time {r['t_max_s']:.2f} s (T* = {r['t_star_max']:.4f}; T*_max not reached)"
        )
        + f", released {100 * r['released_fraction_final']:.1f} %\nfiles: {comp_dir}, {dis_dir}\nreport: {report}"
    )
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.tablet_demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/demo"))
    ap.add_argument("--threads", type=int, default=1, help="OpenMP threads per YADE process (default 1: a second thread gave only 1.15x on 3,456 spheres, and with the other core busy the demo disintegration ran 5.6x slower on 2 threads than on 1: 488 s against 87 s to t = 1.04 s)")
    args = ap.parse_args(argv)
    run(args.out, args.threads)
    return 0


if __name__ == "__main__":
    sys.exit(main())
