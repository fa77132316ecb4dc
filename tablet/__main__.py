"""``python -m tablet run my.toml --out runs/my`` | ``python -m tablet compare a.toml b.toml --out runs/cmp``.

``run``: compaction, disintegration and report of one formulation file (docs/formulations.md); ``compare``:
the same for several, then ``ranking.csv`` and one comparison report.  Everything is checked first (exit 2 with
one line naming file, key, value and what is allowed); finished stages are reused, interrupted ones resumed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from launch.process import interrupt_on_signals
from params import ParameterError

from .compare import compare
from .pipeline import plan, run_formulation


def _overrides(args) -> dict:
    o = {}
    if args.scale is not None:
        o["scale"] = args.scale
    if args.threads is not None:
        o["threads"] = args.threads
    if args.end_time is not None:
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
    args = ap.parse_args(argv)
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
            print(compare(plans, args.out, args.jobs).to_string(index=False))
    except (RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
