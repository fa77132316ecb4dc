"""Liquid uptake, swelling and break-up of a compacted DEM tablet: the YADE adapter of ``disintegration.driver``.

Run ``yade -n -x yade_scripts/disintegrate.py`` (the default compaction folder
``runs/compact_PH101_e15``) or through yade-batch; parameters come from
``readParamsFromTable`` (all of them, with defaults and ranges, in
``disintegration/config.py``) and are validated before YADE builds anything.

This script only loads the compact (or the checkpoint to resume), builds YADE's engines and
hands the scene to the loop as a :class:`yade_scripts.yade_engine.YadeEngine`; the loop itself
(front, swelling, relaxation, stop rule, measures, outputs) is ``disintegration/driver.py``,
tested without YADE against ``testdata/fake_engine.py``.  Outputs: docs/run_format.md.

Exit codes: 0 done, 2 bad parameters, 3 the simulation became invalid (NaN, exploding
speeds, particles leaving the domain; the last good checkpoint is kept), 1 other errors.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.realpath(sys.argv[0]))))

from yade import O, utils  # noqa: E402

import params  # noqa: E402
from disintegration.config import DEFAULTS  # noqa: E402
from disintegration.driver import EXIT_BAD_PARAMETERS, DisintegrationRun  # noqa: E402
from params import ParameterError  # noqa: E402
from params.batch_table import TableError, check_job_table, explain_reader_failure  # noqa: E402
from yade_scripts.yade_engine import YadeEngine, build_engines, load_scene  # noqa: E402


def main() -> int:
    try:  # the job's table line, as literals of declared parameters, before YADE's reader evals it
        check_job_table(os.environ.get("YADE_BATCH"), DEFAULTS)
    except TableError as exc:
        print(f"ERROR: disintegration parameters: {exc}", file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    try:
        utils.readParamsFromTable(noTableOk=True, **DEFAULTS)
    except Exception as exc:  # YADE's reader: unknown column, short row, a value eval cannot read
        why = explain_reader_failure(os.environ.get("YADE_BATCH"), DEFAULTS, exc)
        print(f"ERROR: disintegration parameters: {why}", file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    from yade.params import table

    raw = {k: getattr(table, k) for k in DEFAULTS}
    if not raw["out"] and os.environ.get("YADE_BATCH"):
        raw["out"] = f"runs/disintegrate_{O.tags['description'] or O.tags['d.id']}"
    try:
        run = DisintegrationRun(raw, source=os.environ.get("YADE_BATCH") or "readParamsFromTable defaults")
        if run.nothing_to_do:
            print(f"{run.out}: run already complete (manifest.json present); nothing to do")
            return 0
        scene = run.open()
    except ParameterError as exc:
        print(f"ERROR: {exc}", file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    try:
        load_scene(scene.state_file, scene.fresh)
    except RuntimeError as exc:  # YADE's reader on a truncated, empty or foreign file
        print(
            f"ERROR: disintegration parameters: state = {run.cfg.state!r}: {scene.state_file} cannot be loaded "
            f"by YADE ({str(exc).splitlines()[0][:80]}); allowed: a state saved by yade_scripts/compact.py",
            file=sys.stderr,
        )
        run.abandon()  # nothing of this run was written but its log: leave the folder as it was
        return EXIT_BAD_PARAMETERS
    build_engines(run.damping, params.load_dem().contact_detection)
    return run.execute(YadeEngine())


sys.exit(main())
