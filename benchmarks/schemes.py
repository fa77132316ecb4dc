"""Benchmark: quasi-static against real-time disintegration on one small compact (issue 4).

``make bench`` compacts one small tablet, then swells it over the same
physical window with six settings, two YADE processes at a time:

* ``quasistatic`` (defaults), ``quasistatic_half_step`` (every macro-step bound
  halved), ``quasistatic_half_tol`` (relaxation tolerance halved) - the
  convergence check of the default scheme - and ``quasistatic_double_step``
  (bounds doubled, to show what coarser steps do) and
  ``quasistatic_dt_safety_0.3`` (the time step before), and
  ``quasistatic_equal_mass`` with ``quasistatic_equal_mass_half_step`` (the
  ``relax_mass = "equal"`` option and its own convergence check);
* ``realtime_1e5``, ``realtime_5e4``, ``realtime_1e4`` - the thesis's scheme
  with its radius-update intervals of Figure 5.3 (dt = 1e-6 s).

It prints and writes ``docs/validation/schemes.csv`` (``scheme, particles,
physical_time_s, dem_steps, wall_s, t_star_max, rmse_vs_quasistatic``) and a
plot.  ``rmse_vs_quasistatic`` is the RMSE of the front-face swelling divided
by the default quasi-static run's maximum (so curves that do not reach their
own maximum in the window are not stretched), on the common time grid.
A benchmark, not a test: the real-time runs take most of the time (two
million DEM steps each for the default 2 s window).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from disintegration.config import DEFAULTS, SCHEME_REVISION
from launch.process import interrupt_on_signals, run_script
from measures.curves import normalised_time, rmse_on_grid, swelling_maximum
from runfolder.checkpoint import COMPLETE_MARK, latest_checkpoint
from runfolder.files import PROJECT_ROOT, save_figure, write_csv
from runfolder.manifest import finished_with, load_manifest

COMPACT = {
    "formulation": "PH101_e22",
    "n_particles": {"PH101": 200},
    "die_radius": 0.25e-3,
    "seed": 21,
    "voxel_box_shrink_d50": 0.5,
    "curve_voxel_resolution": 0,
}
STEP_BOUNDS = ("radius_step", "front_step_d50", "dt_max", "dt_min")
SCHEMES = {
    "quasistatic": {},
    "quasistatic_half_step": {k: DEFAULTS[k] / 2 for k in STEP_BOUNDS},
    "quasistatic_half_tol": {"relax_tol": DEFAULTS["relax_tol"] / 2},
    "quasistatic_double_step": {k: DEFAULTS[k] * 2 for k in STEP_BOUNDS},  # extra row: what coarser bounds do
    # extra rows: the time step before (dt_safety 0.3), and equal numerical masses (relax_mass option) with its own
    # half-step check
    "quasistatic_dt_safety_0.3": {"dt_safety": 0.3},
    "quasistatic_equal_mass": {"relax_mass": "equal"},
    "quasistatic_equal_mass_half_step": {"relax_mass": "equal", **{k: DEFAULTS[k] / 2 for k in STEP_BOUNDS}},
    # extra row: the relaxation without the force floor (scheme revision 2's criterion)
    "quasistatic_no_floor": {"relax_force_floor": 0.0},
    "realtime_1e5": {"scheme": "realtime", "update_steps": 100000},
    "realtime_5e4": {"scheme": "realtime", "update_steps": 50000},
    "realtime_1e4": {"scheme": "realtime", "update_steps": 10000},
}


def run(workdir: Path, window: float, particles: int) -> tuple[pd.DataFrame, dict]:
    workdir = workdir.resolve()
    compact = workdir / "compact"
    if not (compact / "manifest.json").exists():
        p = dict(COMPACT, n_particles={"PH101": particles}, out=str(compact))
        res = run_script("compact.py", p, workdir / "compact_job")
        if res.returncode != 0:
            raise RuntimeError(f"compaction failed; see {res.stdout_path}")
    jobs = {}
    for name, extra in SCHEMES.items():
        out = workdir / name
        p = dict(
            state=str(compact),
            out=str(out),
            end_time=window,
            stop="end_time",
            snapshot_interval=0.0,
            vtk=False,
            voxel_resolution=50,
            porosity_every=5,
            **extra,
        )
        jobs[name] = (p, out)
    order = [
        "realtime_1e4",
        "realtime_5e4",
        "quasistatic",
        "quasistatic_half_step",
        "quasistatic_half_tol",
        "quasistatic_double_step",
        "quasistatic_dt_safety_0.3",
        "quasistatic_equal_mass",
        "quasistatic_equal_mass_half_step",
        "quasistatic_no_floor",
        "realtime_1e5",
    ]
    # the two long real-time runs side by side, the short quasi-static ones one after another beside them
    with ThreadPoolExecutor(max_workers=3) as pool:
        futs = {n: pool.submit(run_or_reuse, n, *jobs[n], workdir) for n in order}
        series = {n: f.result() for n, f in futs.items()}
    return summarise(series, particles), series


COMMON = ("scheme", "end_time", "liquid_mode")
COMPARED = {
    "quasistatic": COMMON
    + STEP_BOUNDS
    + ("relax_tol", "relax_damping", "relax_force_floor", "relax_mass", "dt_safety"),
    "realtime": COMMON + ("update_steps", "rt_dt"),
}


def _same_parameters(out: Path, p: dict) -> bool:
    """Whether a finished run used these settings of its scheme (explicit ones, else the current defaults)."""
    keys = COMPARED[p.get("scheme", DEFAULTS["scheme"])]
    return finished_with(out, {k: p.get(k, DEFAULTS[k]) for k in keys}) is not None


def current_revision(out: Path, p: dict) -> bool:
    """Whether every segment of the run in ``out`` (finished, or its newest checkpoint) used the current scheme
    revision."""
    want = [SCHEME_REVISION[p.get("scheme", DEFAULTS["scheme"])]]
    if (out / "manifest.json").exists():
        res = load_manifest(out, required=True).get("results", {})
        return res.get("scheme_revisions_all_segments", [res.get("scheme_revision", 1)]) == want
    ck = latest_checkpoint(out) if out.exists() else None
    return ck is None or sorted(set(json.loads((ck / COMPLETE_MARK).read_text()).get("scheme_revisions", [1]))) == want


def run_or_reuse(name, p, out, workdir, same_parameters=None):
    """Run (or reuse) one disintegration; ``same_parameters(out, p)`` decides whether a finished run still counts.

    Runs made by an older revision of the scheme's numerics (``config.SCHEME_REVISION``) are run again,
    finished or not, so a bench never mixes code versions.
    """
    same_parameters = same_parameters or _same_parameters
    finished = (out / "manifest.json").exists()
    if out.exists() and (not current_revision(out, p) or (finished and not same_parameters(out, p))):
        shutil.rmtree(out)  # older numerics, or a finished run with other parameters (older defaults): run again
    if not (out / "manifest.json").exists():  # finished runs with these parameters are reused (the bench resumes)
        p = dict(p, resume=1) if (out / "checkpoint").exists() else p
        res = run_script("disintegrate.py", p, workdir / f"{name}_job")
        if res.returncode != 0:
            raise RuntimeError(f"{name} failed (exit {res.returncode}); see {res.stdout_path}")
    man = load_manifest(out, required=True)
    ts = pd.read_csv(out / "timeseries.csv")
    return man, ts


def summarise(series: dict, particles: int) -> pd.DataFrame:
    ref_man, ref = series["quasistatic"]
    smax = float(np.nanmax(ref["swelling_m"]))
    rows = []
    for name, (man, ts) in series.items():
        h0, d = man["results"]["h0_m"], man["results"]["diffusivity_for_t_star_m2_s"]
        s = ts["swelling_m"].fillna(0.0).to_numpy()
        t = ts["time_s"].to_numpy()
        rows.append(
            {
                "scheme": name,
                "particles": particles,
                "physical_time_s": round(float(t[-1]), 4),
                "dem_steps": man["dem_steps"],
                "wall_s": round(man["wall_s"], 1),
                "t_star_max": float(normalised_time(swelling_maximum(t, s)[0], d, h0)),
                "rmse_vs_quasistatic": rmse_on_grid(ref["time_s"], ref["swelling_m"].fillna(0) / smax, t, s / smax),
                "final_swelling_um": round(1e6 * float(s[-1]), 3),
            }
        )
    return pd.DataFrame(rows)


def plot(series: dict, path: Path, title: str | None = None) -> None:
    """Front-face swelling of every run (``{name: (manifest, timeseries)}``); real-time runs dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, (_, ts) in series.items():
        ax.plot(ts["time_s"], 1e6 * ts["swelling_m"], label=name, ls="--" if name.startswith("realtime") else "-")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("front-face swelling [um]")
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)
    save_figure(fig, path)
    plt.close(fig)


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(prog="python -m benchmarks.schemes")
    ap.add_argument("--workdir", type=Path, default=PROJECT_ROOT / "runs" / "bench_schemes")
    ap.add_argument("--window", type=float, default=2.0, help="physical time simulated by every scheme [s]")
    ap.add_argument("--particles", type=int, default=200)
    args = ap.parse_args(argv)
    df, series = run(args.workdir, args.window, args.particles)
    write_csv(PROJECT_ROOT / "docs" / "validation" / "schemes.csv", df.drop(columns=["final_swelling_um"]))
    plot(series, PROJECT_ROOT / "docs" / "validation" / "schemes.png")
    print(df.to_string(index=False))
    d = df.set_index("scheme")
    print(
        "\nDEM steps realtime_1e5 / quasistatic = "
        f"{d.loc['realtime_1e5', 'dem_steps'] / d.loc['quasistatic', 'dem_steps']:.0f}x"
    )
    print(f"({args.particles} PH101 spheres, window {args.window} s; runs in {args.workdir})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
