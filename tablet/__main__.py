"""``python -m tablet run my.toml --out runs/my`` | ``python -m tablet compare a.toml b.toml --out runs/cmp`` |
``python -m tablet calibrate-z curve.csv my.toml --out runs/my``.

``run``: compaction, disintegration and report of one formulation file (docs/formulations.md); ``compare``:
the same for several, then ``ranking.csv`` and one comparison report; ``calibrate-z``: the file's compaction,
then ``z`` (section 6.3.1) and ``L = a t^b`` fitted to a measured penetration curve on that compact's pores
(:mod:`analysis.calibrate_z`), written to ``<curve>.z.toml`` for the file's ``z_file`` / ``power_law_file``.
Everything is checked first (exit 2 with one line naming file, key, value and what is allowed); finished stages
are reused, interrupted ones resumed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from launch.process import interrupt_on_signals
from params import ParameterError

from .compare import compare
from .pipeline import compact_formulation, plan, run_formulation


def _overrides(args) -> dict:
    o = {}
    if args.scale is not None:
        o["scale"] = args.scale
    if args.threads is not None:
        o["threads"] = args.threads
    if getattr(args, "end_time", None) is not None:
        o["end_time"] = args.end_time
    return o


def main(argv=None) -> int:
    interrupt_on_signals()
    ap = argparse.ArgumentParser(prog="python -m tablet", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("run", "compare"):
        s = sub.add_parser(name)
        s.add_argument("files", nargs=1 if name == "run" else "+", type=Path, help="formulation file(s) (TOML)")
        s.add_argument("--out", type=Path, required=True, help="folder of the run(s)")
        s.add_argument("--scale", type=float, default=None, help="share of the Appendix A.2 particle counts")
        s.add_argument("--threads", type=int, default=None, help="YADE threads per run")
        s.add_argument("--end-time", type=float, default=None, help="latest physical time of the swelling [s]")
        if name == "compare":
            s.add_argument("--jobs", type=int, default=1, help="formulations at a time")
            s.add_argument("--backend", choices=["local", "dask"], default="local", help="threads here, or Dask")
            s.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a local cluster)")
    s = sub.add_parser("calibrate-z")
    s.add_argument("curve", type=Path, help="measured penetration curve (CSV, units in the header)")
    s.add_argument("files", nargs=1, type=Path, help="formulation file (TOML)")
    s.add_argument("--out", type=Path, required=True, help="folder of the run (its compaction is reused by run)")
    s.add_argument("--scale", type=float, default=None, help="share of the Appendix A.2 particle counts")
    s.add_argument("--threads", type=int, default=None, help="YADE threads")
    s.add_argument("--z-out", type=Path, default=None, help="TOML to write (default: <curve>.z.toml)")
    args = ap.parse_args(argv)
    if args.cmd == "calibrate-z":
        return _calibrate_z(args)
    try:
        if args.cmd == "run":
            plans = [plan(args.files[0], args.out, _overrides(args))]
        else:
            plans = [plan(f, args.out / f.stem, _overrides(args)) for f in args.files]
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        if args.cmd == "run":
            man = run_formulation(plans[0])
            r = man["results"]
            print(
                f"{plans[0].name}: t_max = {r['t_max_s']:.3g} s, T*_max = {r['t_star_max']:.4g}, swelling maximum "
                f"{1e6 * r['swelling_max_m']:.1f} um ({r['stop_reason']})"
            )
        else:
            table = compare(plans, args.out, args.jobs, backend=args.backend, scheduler=args.scheduler)
            print(table.to_string(index=False))
    except (RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


def _calibrate_z(args) -> int:
    from analysis.calibrate_z import calibrate
    from liquid.penetration import read_curve

    o = _overrides(args)
    try:
        read_curve(args.curve)  # a curve it cannot use is an error before the compaction runs
        pl = plan(args.files[0], args.out, o, compaction_only=True)
    except (ParameterError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        compact = compact_formulation(pl)
        print(calibrate(args.curve, compact, args.z_out))
    except (ParameterError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
