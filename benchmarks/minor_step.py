"""Benchmark: how coarse may the macro steps be for fast-swelling minor particles (issue 4)?

A freshly wetted CCS particle grows about 20x faster (relative to its size) than
PH101 (Eq. 5.4 at onset: ``f_w D rho_s (q_max - 1) / (rho_w r0^2)``, Table 4.2),
so the quasi-static bound of 1 % radius change per macro step cuts every step
to a few milliseconds while the front is wetting new CCS particles, although
the packing barely needs relaxing after each (50 DEM steps).  The bound of the
minor materials (every material but the formulation's main one) is its own
parameter, ``radius_step_minor``; this benchmark measures what it does.

``make bench-minor-step`` compacts one small PH101 + 8 % CCS tablet (the most
CCS of Table 5.3) and swells it over the same physical window with the
power-law front of that formulation, two YADE processes at a time:

* ``reference`` - every particle at the main bound (``radius_step`` 1 %, the
  converged default of ``make bench``);
* ``minor_2pct``, ``minor_4pct`` (the default), ``minor_8pct`` - coarser bounds for the CCS;
* ``minor_4pct_half_step`` - every bound of ``minor_4pct`` halved (the
  convergence check of the issue, for that setting: ``rmse_vs_half_step``).

It prints and writes ``docs/validation/minor_step.csv`` (and the curves, ``minor_step.png``;``run, particles,
radius_step_minor, physical_time_s, updates, dem_steps, wall_s, t_star_max,
rmse_vs_reference, rmse_vs_half_step, final_swelling_um``).  ``rmse_vs_reference`` is the RMSE of the
front-face swelling divided by the reference run's maximum, on the common
time grid (as ``make bench``).  A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.schemes import plot, run_or_reuse
from disintegration.config import DEFAULTS
from launch.process import interrupt_on_signals, run_script
from measures.curves import normalised_time, rmse_on_grid, swelling_maximum
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import load_manifest, same_parameters

FORMULATION = "PH101_CCS8"
COMPACT = {
    "formulation": FORMULATION,
    "n_particles": {"PH101": 634, "CCS": 166},
    "die_radius": 0.30e-3,
    "seed": 8,
    "voxel_box_shrink_d50": 0.5,
    "curve_voxel_resolution": 0,
}
HALF = {k: DEFAULTS[k] / 2 for k in ("radius_step", "front_step_d50", "dt_max", "dt_min")}
RUNS = {
    "reference": {"radius_step_minor": DEFAULTS["radius_step"]},
    "minor_2pct": {"radius_step_minor": 0.02},
    "minor_4pct": {"radius_step_minor": 0.04},
    "minor_8pct": {"radius_step_minor": 0.08},
    "minor_4pct_half_step": {"radius_step_minor": 0.02, **HALF},
}
COMPARED = (
    "liquid_mode",
    "end_time",
    "radius_step",
    "radius_step_minor",
    "front_step_d50",
    "dt_max",
    "dt_min",
    "relax_tol",
    "relax_damping",
    "relax_mass",
    "dt_safety",
)


def _effective(params: dict) -> dict:
    d = {k: params.get(k, DEFAULTS[k]) for k in COMPARED}
    if d["radius_step_minor"] is None:  # None (older runs): the main bound
        d["radius_step_minor"] = d["radius_step"]
    return d


def _same_parameters(out: Path, p: dict) -> bool:
    """Whether the finished run in ``out`` used the settings of ``p`` that the bench compares (defaults filled in)."""
    man = load_manifest(out, required=True)
    return same_parameters(_effective(man["parameters"]), _effective(p))


def run(workdir: Path, window: float, jobs: int = 2) -> tuple[pd.DataFrame, dict]:
    workdir = workdir.resolve()
    compact = workdir / "compact"
    if not (compact / "manifest.json").exists():
        res = run_script("compact.py", dict(COMPACT, out=str(compact)), workdir / "compact_job")
        if res.returncode != 0:
            raise RuntimeError(f"compaction failed; see {res.stdout_path}")
    base = dict(
        state=str(compact),
        liquid_mode="power_law",
        end_time=window,
        stop="end_time",
        snapshot_interval=0.0,
        vtk=False,
        voxel_resolution=50,
        porosity_every=5,
    )
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futs = {
            n: pool.submit(
                run_or_reuse, n, dict(base, out=str(workdir / n), **extra), workdir / n, workdir, _same_parameters
            )
            for n, extra in RUNS.items()
        }
        series = {n: f.result() for n, f in futs.items()}
    return summarise(series), series


def summarise(series: dict) -> pd.DataFrame:
    _, ref = series["reference"]
    smax = float(np.nanmax(ref["swelling_m"]))

    def curve(name):
        ts = series[name][1]
        return ts["time_s"], ts["swelling_m"].fillna(0.0) / smax

    rows = []
    for name, (man, ts) in series.items():
        h0, d = man["results"]["h0_m"], man["results"]["diffusivity_for_t_star_m2_s"]
        t, s = ts["time_s"].to_numpy(), ts["swelling_m"].fillna(0.0).to_numpy()
        minor = man["parameters"].get("radius_step_minor")
        rows.append(
            {
                "run": name,
                "particles": sum(man["results"]["particles"].values()),
                "radius_step_minor": minor if minor is not None else man["parameters"]["radius_step"],
                "physical_time_s": round(float(t[-1]), 4),
                "updates": man["results"]["updates"],
                "dem_steps": man["dem_steps"],
                "wall_s": round(man["wall_s"], 1),
                "t_star_max": float(normalised_time(swelling_maximum(t, s)[0], d, h0)),
                "rmse_vs_reference": rmse_on_grid(ref["time_s"], ref["swelling_m"].fillna(0) / smax, t, s / smax),
                "rmse_vs_half_step": rmse_on_grid(*curve(name), *curve(f"{name}_half_step"))
                if f"{name}_half_step" in series
                else np.nan,
                "final_swelling_um": round(1e6 * float(s[-1]), 3),
            }
        )
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", type=Path, default=PROJECT_ROOT / "runs" / "bench_minor_step")
    ap.add_argument("--window", type=float, default=4.0, help="physical time of every run [s]")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--csv", type=Path, default=PROJECT_ROOT / "docs" / "validation" / "minor_step.csv")
    args = ap.parse_args(argv)
    table, series = run(args.workdir, args.window, args.jobs)
    write_csv(args.csv, table)
    plot(
        series,
        PROJECT_ROOT / "docs" / "validation" / "minor_step.png",
        f"{FORMULATION}: macro-step bound of the CCS particles",
    )
    print(table.to_string(index=False))
    ref = table.set_index("run")
    for name in ref.index:
        if name != "reference":
            print(
                f"{name}: {ref.at['reference', 'updates'] / ref.at[name, 'updates']:.2f}x fewer updates, "
                f"{ref.at['reference', 'wall_s'] / ref.at[name, 'wall_s']:.2f}x less wall time than the reference"
            )
    print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
