"""Validation against the thesis's tables, written to ``docs/validation.md``.

Each part of the pipeline writes its own section (``docs/validation/<name>.md``
plus CSVs with the numbers); :func:`assemble` concatenates the sections into
``docs/validation.md``.  Only measured (computed) numbers go in, with the
command that produced them.

``python -m campaigns.validation foundation`` computes the pure-model checks:
the closed-form swelling capacity against Table 4.2 and the ``z`` regressions
against Tables 6.4 and 6.5.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import params
from launch.process import interrupt_on_signals
from runfolder.files import PROJECT_ROOT

from ..sections import SectionWouldLose, assemble, write_section
from .compaction_runs import (
    COMPACTION_REDUCED_SCALE,
    bench_paragraph,
    compaction_runs,
    compaction_section,
    plot_compaction_curves,
)
from .disintegration_runs import (
    CSV,
    CSV_COLUMNS,
    DISINTEGRATION_COLUMNS,
    DISINTEGRATION_REPORTED,
    THICKNESS_RERUNS,
    disintegration_plan,
    disintegration_runs,
    disintegration_section,
    eps0_in_cylinder,
    progress_text,
    rigid_drift,
    scale_text,
    thesis_trends,
    thickness_maximum,
    thickness_rerun_rows,
    thickness_rerun_text,
    wetted_porosity_comparison,
)
from .foundation import (
    foundation_section,
    swelling_capacity_table,
    z_tables,
)
from .schemes import (
    schemes_section,
)

__all__ = [
    "CSV",
    "CSV_COLUMNS",
    "SectionWouldLose",
    "COMPACTION_REDUCED_SCALE",
    "DISINTEGRATION_COLUMNS",
    "DISINTEGRATION_REPORTED",
    "THICKNESS_RERUNS",
    "bench_paragraph",
    "compaction_runs",
    "compaction_section",
    "disintegration_plan",
    "disintegration_runs",
    "disintegration_section",
    "eps0_in_cylinder",
    "foundation_section",
    "plot_compaction_curves",
    "progress_text",
    "rigid_drift",
    "scale_text",
    "schemes_section",
    "swelling_capacity_table",
    "thesis_trends",
    "thickness_maximum",
    "thickness_rerun_rows",
    "thickness_rerun_text",
    "wetted_porosity_comparison",
    "z_tables",
    "main",
]


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(prog="python -m campaigns.validation")
    ap.add_argument("section", choices=["foundation", "compaction", "disintegration", "schemes", "assemble"])
    ap.add_argument(
        "--workdir",
        type=Path,
        default=PROJECT_ROOT / "runs" / "validation_compaction",
        help="compaction runs (input of the disintegration section)",
    )
    ap.add_argument("--disintegration-workdir", type=Path, default=PROJECT_ROOT / "runs" / "validation_disintegration")
    ap.add_argument("--only", default=None, help="disintegration: run only the runs whose name contains this")
    ap.add_argument("--threads", type=int, default=1, help="disintegration: YADE threads per run")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--reuse-only", action="store_true", help="report finished runs only, run nothing new")
    ap.add_argument(
        "--dem-params",
        choices=params.DEM_PARAMS,
        default="thesis",
        help="compaction: the Luding set (thesis: the thesis's section; calibrated: its own)",
    )
    args = ap.parse_args(argv)
    if args.section == "foundation":
        print(f"wrote {write_section('foundation', foundation_section())}")
    elif args.section == "compaction" and args.dem_params != "thesis":
        from .. import compaction_validation as cv

        missing = cv.run_plan(args.dem_params, jobs=args.jobs, reuse_only=args.reuse_only)
        print(f"wrote {write_section(f'compaction_{args.dem_params}', cv.section(args.dem_params, missing=missing))}")
    elif args.section == "compaction":
        try:
            text = compaction_section(args.workdir, args.jobs, args.reuse_only)
        except SectionWouldLose as e:
            print(f"python -m campaigns.validation compaction: {e}", file=sys.stderr)
            return 2
        print(f"wrote {write_section('compaction', text)}")
    elif args.section == "disintegration":
        try:
            section_text = disintegration_section(
                args.workdir, args.disintegration_workdir, args.jobs, args.reuse_only, args.only, args.threads
            )
        except SectionWouldLose as e:
            print(f"python -m campaigns.validation disintegration: {e}", file=sys.stderr)
            return 2
        print(f"wrote {write_section('disintegration', section_text)}")
    elif args.section == "schemes":
        print(f"wrote {write_section('schemes', schemes_section())}")
    else:
        print(f"wrote {assemble()}")
    return 0
