"""Command line of the virtual DoE.

::

    python -m doe run params/doe/tiny.toml --backend dask --workers 2 --out runs/doe_tiny
    python -m doe run params/doe/thesis.toml --backend dask --scheduler tcp://10.0.0.5:8786 \\
        --out /shared/runs/doe_thesis
    python -m doe run params/doe/tiny.toml --backend yade-batch --workers 2 --out runs/doe_tiny_yb
    python -m doe collect runs/doe_tiny          # results.csv, failures.csv, fig_6_10.png, report.html
    python -m doe expand params/doe/thesis.toml  # list the points (formulation, particles, z, prior pressure)
    python -m doe tables params/doe/thesis.toml  # params/batch/doe_thesis_*.table for yade-batch by hand

Exit codes: 0 all points done, 1 some failed, 2 bad spec or arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from runfolder.files import PROJECT_ROOT


def _post(out: Path, point_reports: bool = False) -> None:
    from .collect import collect
    from .maps import maps_for_sweep
    from .report import build_report

    collect(out)
    for p in maps_for_sweep(out):
        print(f"wrote {p}")
    print(f"wrote {build_report(out, point_reports=point_reports)}")


MAX_POINTS = 500
"""Largest design ``run`` starts without ``--allow-large``: the thesis's DoE (Table 6.3) has 12 points, and a
reduced-scale point costs tens of minutes here, so 500 are weeks of this machine."""
MAX_WORKERS = 64


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers = {text!r}: a whole number from 1 to {MAX_WORKERS}") from None
    if not 1 <= n <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"--workers = {n}: allowed 1 to {MAX_WORKERS}")
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m doe",
        description="Virtual design of experiments over porosity and disintegrant content (Table 6.3, Figure 6.10).",
    )
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run (or resume) a DoE sweep, then collect")
    r.add_argument("spec", help="DoE spec TOML (or a name in params/doe/)")
    r.add_argument("--backend", choices=["dask", "yade-batch", "local"], default="dask")
    r.add_argument(
        "--scheduler",
        default=None,
        help="address of a running Dask scheduler (tcp://host:port); default: a local cluster on 127.0.0.1",
    )
    r.add_argument(
        "--workers", type=_workers, default=2, help="points at once (Dask local workers, yade-batch -j, threads)"
    )
    r.add_argument("--allow-large", action="store_true", help=f"run a design of more than {MAX_POINTS} points")
    r.add_argument("--out", type=Path, default=None, help="sweep folder (default runs/doe_<name>)")
    r.add_argument("--table-dir", type=Path, default=None, help="yade-batch tables (default params/batch/doe_<name>/)")
    r.add_argument("--quiet", action="store_true", help="no progress lines on stdout (progress.log is still written)")
    r.add_argument("--point-reports", action="store_true", help="also build each point's run report (analysis.report)")
    c = sub.add_parser("collect", help="results.csv, maps and report of a sweep folder")
    c.add_argument("out", type=Path)
    c.add_argument("--point-reports", action="store_true")
    e = sub.add_parser("expand", help="print the points of a spec")
    e.add_argument("spec")
    t = sub.add_parser("tables", help="write yade-batch tables to run the DoE by hand (first attempt pressures)")
    t.add_argument("spec")
    t.add_argument(
        "--out",
        default=None,
        help="sweep folder written into the tables, relative to the project root (default runs/doe_<name>)",
    )
    t.add_argument("--table-dir", type=Path, default=None)
    args = ap.parse_args(argv)

    from params import ParameterError

    from .spec import load_spec

    if args.cmd == "collect":
        if not (args.out / "sweep.json").exists():
            print(f"error: {args.out} is not a sweep folder (no sweep.json)", file=sys.stderr)
            return 2
        _post(args.out, args.point_reports)
        return 0
    try:
        spec = load_spec(args.spec)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.cmd == "expand":
        from .points import expand

        for p in expand(spec):
            print(
                f"{p.id:24s} {p.info['formulation']:11s} particles {p.info['particles']} z {p.info['z']:.5f} "
                f"({p.info['z_method']}) prior {p.info['pressure_prior_Pa'] / 1e6:.0f} MPa"
            )
        print(f"{spec.n_points} points")
        return 0
    if args.cmd == "tables":
        from .backends import write_manual_tables
        from .points import expand

        for p in write_manual_tables(spec, expand(spec), args.out or f"runs/doe_{spec.name}", args.table_dir):
            print(f"wrote {p}")
        return 0
    if spec.n_points > MAX_POINTS and not args.allow_large:
        print(
            f"error: {args.spec}: the design has {spec.n_points} points (product of the factors' levels); "
            f"allowed without --allow-large: at most {MAX_POINTS}",
            file=sys.stderr,
        )
        return 2
    from launch.process import interrupt_on_signals
    from runfolder.lock import RunFolderBusy

    from .sweep import run_sweep

    out = args.out or PROJECT_ROOT / "runs" / f"doe_{spec.name}"
    interrupt_on_signals()  # Ctrl-C and SIGTERM end the sweep and its YADE processes within seconds
    try:
        res = run_sweep(
            spec,
            out,
            backend=args.backend,
            workers=args.workers,
            scheduler=args.scheduler,
            quiet=args.quiet,
            table_dir=args.table_dir,
        )
    except KeyboardInterrupt as exc:
        print(f"interrupted ({exc or 'Ctrl-C'}): the same command resumes the sweep in {out}", file=sys.stderr)
        return 130
    except RunFolderBusy as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _post(Path(out), args.point_reports)
    print(
        f"{len(res['done'])} done ({len(res['skipped'])} already before), "
        f"{len(res['failed'])} failed: {', '.join(res['failed']) or '-'}"
    )
    return 1 if res["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
