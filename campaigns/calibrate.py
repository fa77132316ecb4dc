"""Calibrate the Luding law: ``porosity`` (all points at once) or ``profile`` (k1, kp against one profile).

``python -m campaigns.calibrate porosity ...`` fits the parameters to the porosity inside the
tablet at several (formulation, pressure) points at once: see :mod:`campaigns.calibrate_porosity`.
The rest of this module is the profile calibration, ``k1`` (and optionally ``kp``) against an
experimental compression profile.

Usage::

    python -m campaigns.calibrate [profile] --profile exp.csv --formulation PH101_e15 \\
        --k1 500,1000,2000,5000,10000,20000 [--target-porosity 0.146 --kp-factors 6,14,30] \\
        [--particles 300 --die-radius 0.3e-3] --out runs/calibration

The profile CSV has ``pressure_Pa`` (or ``pressure_MPa``) and ``porosity``
(fraction, the in-die volume porosity) columns, optionally ``time_s``.  Each
grid point is a compaction run of ``yade_scripts/compact.py`` on the same seeded
packing; the grid is written as a yade-batch table and run by ``yade-batch``
(``--backend local`` runs the same jobs as plain ``yade -x`` processes).  The
simulated profile is the cylinder porosity between the punches against the
reported pressure - the quantity a compaction simulator measures.

Writes ``calibration.json`` (chosen values, grids and RMSEs), ``k1_grid.csv``,
``kp_grid.csv`` and ``calibration.png`` in ``--out``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd

from compaction.luding_fit import best_k1, kp_for_porosity, loading_branch, scaled_loading_rmse
from launch.process import YADE_SCRIPTS, batch_command, die_with_parent, interrupt_on_signals, run_script, table_value
from runfolder.files import PROJECT_ROOT, save_figure, write_csv, write_json, write_text
from runfolder.manifest import load_manifest


def read_profile(path) -> pd.DataFrame:
    """Experimental profile with ``pressure_Pa`` and ``porosity`` (and optional ``time_s``)."""
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError) as exc:
        raise SystemExit(f"error: cannot read profile {path}: {exc}")
    if "pressure_Pa" not in df and "pressure_MPa" in df:
        df["pressure_Pa"] = df["pressure_MPa"] * 1e6
    for col in ("pressure_Pa", "porosity"):
        if col not in df:
            raise SystemExit(f"error: profile {path} needs a column {col!r} (have {list(df.columns)})")
    # a fraction below 1; a profile made by the simulator itself may dip below 0 at high pressure,
    # where the cylinder porosity counts sphere overlaps twice, so negative values are accepted
    if not (df.porosity.notna().all() and (df.porosity < 1).all() and (df.porosity > -1).all()):
        raise SystemExit(f"error: profile {path}: porosity must be a finite fraction below 1")
    return df


def run_grid(jobs: dict[str, dict], workdir: Path, backend: str, parallel: int) -> dict[str, Path]:
    """Run compaction jobs (name -> parameters); returns name -> run folder."""
    workdir.mkdir(parents=True, exist_ok=True)
    for name, p in jobs.items():
        p["out"] = str(workdir / name)
    if backend == "yade-batch":
        names = sorted({k for p in jobs.values() for k in p})
        lines = ["description " + " ".join(names)]
        lines += [f"{name} " + " ".join(table_value(p[k]) for k in names) for name, p in jobs.items()]
        table = write_text(workdir / "grid.table", "\n".join(lines) + "\n")
        subprocess.run(
            batch_command(table, YADE_SCRIPTS / "compact.py", parallel, 1, str(workdir / "@.log")),
            cwd=workdir,
            check=False,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.STDOUT,
            preexec_fn=die_with_parent,  # a killed calibration takes yade-batch and its jobs along
        )
    else:
        with ThreadPoolExecutor(max_workers=parallel) as pool:
            list(pool.map(lambda item: run_script("compact.py", item[1], workdir / f"{item[0]}.job"), jobs.items()))
    out = {}
    for name, p in jobs.items():
        man = Path(p["out"]) / "manifest.json"
        if not man.exists():
            raise SystemExit(f"error: calibration run {name} did not finish; see {workdir}")
        out[name] = Path(p["out"])
    return out


def simulated_branch(run: Path, abscissa: str):
    curve = pd.read_csv(run / "compaction.csv").rename(columns={"pressure_reported_Pa": "pressure_Pa"})
    return loading_branch(curve[curve.phase.isin(["approach", "load"])], abscissa, porosity="porosity_cylinder")


def calibrate(args) -> dict:
    exp = read_profile(args.profile)
    exp_branch = loading_branch(exp, args.abscissa)
    base = {"formulation": args.formulation, "seed": args.seed}
    if args.particles:
        base["n_particles"] = {m: int(round(args.particles * w)) for m, w in _components(args.formulation).items()}
    if args.die_radius:
        base["die_radius"] = args.die_radius
    k1_jobs = {f"k1_{int(k)}": dict(base, k1=float(k)) for k in args.k1}
    runs = run_grid(k1_jobs, args.out / "k1", args.backend, args.jobs)
    rows = []
    for (name, run), k in zip(runs.items(), args.k1):
        rows.append(
            {
                "k1_N_m": k,
                "rmse_scaled": scaled_loading_rmse(simulated_branch(run, args.abscissa), exp_branch, args.abscissa),
            }
        )
    k1_grid = pd.DataFrame(rows)
    k1_opt, k1_best_grid = best_k1(k1_grid.k1_N_m, k1_grid.rmse_scaled)
    write_csv(args.out / "k1_grid.csv", k1_grid)
    result = {
        "k1_N_m": k1_opt,
        "k1_best_grid_N_m": k1_best_grid,
        "abscissa": args.abscissa,
        "profile": str(args.profile),
        "k1_grid": rows,
    }
    if args.target_porosity is not None:
        kps = [f * k1_opt for f in args.kp_factors]
        kp_jobs = {f"kp_{int(kp)}": dict(base, k1=k1_opt, kp=float(kp)) for kp in kps}
        kp_runs = run_grid(kp_jobs, args.out / "kp", args.backend, args.jobs)
        kp_rows = []
        for (name, run), kp in zip(kp_runs.items(), kps):
            man = load_manifest(run, required=True)
            kp_rows.append(
                {
                    "kp_N_m": kp,
                    "final_porosity_cylinder": man["results"]["porosity_cylinder_final"],
                    "final_porosity_voxel": man["results"]["porosity_voxel_final"],
                }
            )
        kp_grid = pd.DataFrame(kp_rows)
        write_csv(args.out / "kp_grid.csv", kp_grid)
        result["kp_grid"] = kp_rows
        result["target_porosity"] = args.target_porosity
        result["kp_N_m"] = kp_for_porosity(kp_grid.kp_N_m, kp_grid.final_porosity_cylinder, args.target_porosity)
    _plot(args, runs, exp_branch, k1_grid, k1_opt)
    write_json(args.out / "calibration.json", result)
    return result


def _components(formulation):
    import params

    return params.load_formulation(formulation).components


def _plot(args, runs, exp_branch, k1_grid, k1_opt):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from measures.curves import minmax_scale

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    xe, ee = exp_branch
    scale = 1e-6 if args.abscissa == "pressure" else 1.0
    a.plot(xe * scale, minmax_scale(ee), "k-", lw=2.5, label="experiment")
    for (name, run), k in zip(runs.items(), args.k1):
        xs, es = simulated_branch(run, args.abscissa)
        a.plot(xs * scale, minmax_scale(es), lw=1, label=f"k1 = {k:g} N/m")
    a.set_xlabel("pressure [MPa]" if args.abscissa == "pressure" else "normalised loading time [-]")
    a.set_ylabel("scaled porosity [-]")
    if args.abscissa == "pressure":
        a.set_xscale("log")
    a.legend(fontsize=7)
    b.semilogx(k1_grid.k1_N_m, k1_grid.rmse_scaled, "o-")
    b.axvline(k1_opt, color="r", ls="--", label=f"optimum {k1_opt:.0f} N/m")
    b.set_xlabel("k1 [N/m]")
    b.set_ylabel("RMSE of scaled porosity [-]")
    b.legend()
    save_figure(fig, args.out / "calibration.png")
    plt.close(fig)


def parse(argv=None):
    ap = argparse.ArgumentParser(prog="python -m campaigns.calibrate", description=__doc__.split("\n\n")[0])
    floats = lambda s: [float(v) for v in s.split(",")]  # noqa: E731
    ap.add_argument("--profile", type=Path, required=True, help="experimental compression profile CSV")
    ap.add_argument("--formulation", default="PH101_e15")
    ap.add_argument(
        "--k1", type=floats, default=[500, 1000, 2000, 5000, 10000, 20000], help="k1 grid [N/m], comma separated"
    )
    ap.add_argument("--target-porosity", type=float, default=None, help="final porosity (fraction) that kp must reach")
    ap.add_argument("--kp-factors", type=floats, default=[6, 14, 30], help="kp grid as multiples of the chosen k1")
    ap.add_argument("--abscissa", choices=["pressure", "time"], default="pressure")
    ap.add_argument("--particles", type=int, default=None, help="total particles per run (default: thesis scale)")
    ap.add_argument("--die-radius", type=float, default=None, help="die radius [m]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2, help="simultaneous runs")
    ap.add_argument("--backend", choices=["yade-batch", "local"], default="yade-batch")
    ap.add_argument("--out", type=Path, default=PROJECT_ROOT / "runs" / "calibration")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["porosity"]:  # the fit of all (pressure, porosity) points at once
        from .calibrate_porosity import main as porosity_main

        return porosity_main(argv[1:])
    if argv[:1] == ["profile"]:
        argv = argv[1:]
    from .calibrate_porosity import run_owned

    res, code = run_owned(calibrate, parse(argv))
    if code:
        return code
    print(json.dumps({k: v for k, v in res.items() if not k.endswith("grid")}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
