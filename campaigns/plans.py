"""What the run-plan campaigns (``ccs_trend``, ``break_up``) share: reuse of finished runs, one run of a plan,
and the ``run | report | plan`` command line.

A plan maps a run name to the parameters of its script (``out`` its folder, ``state`` a disintegration's
compact, ``resume`` so that an interrupted run continues).  A finished run whose manifest carries the same
parameters is reused, never rerun (:func:`runfolder.manifest.finished_with`).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

from disintegration.config import PREDATES
from launch.process import Interrupted, interrupt_on_signals, interrupted, run_script
from runfolder.lock import RunFolderBusy, owned
from runfolder.manifest import finished_with, load_manifest, same_parameters

from .sections import write_section


def reusable(p: dict) -> dict:
    """The parameters a finished run must carry to be reused (the flags that only say how to start it left out)."""
    return {k: v for k, v in p.items() if k not in ("resume",)}


def finished(p: dict):
    """The manifest of the finished run of plan entry ``p``, or None.  A parameter the run's manifest does not
    record (the run predates it) matches where the plan asks for what the code did before it existed
    (:data:`disintegration.config.PREDATES`)."""
    want = reusable(p)
    have = load_manifest(Path(p["out"])).get("parameters") or {}
    for k, before in PREDATES.items():
        if k in want and have and k not in have:
            then = before(have) if callable(before) else before
            if same_parameters({"k": then}, {"k": want[k]}):
                del want[k]
    return finished_with(Path(p["out"]), want)


class Record:
    """A campaign's committed table read back by key: the record of finished runs whose folders are gone.

    Run folders live in ``runs/``, which git ignores and a new machine does not have; the tables in
    ``docs/validation/`` are committed.  A table function takes a run's row from its folder when the run is
    finished there and from the record otherwise, so that regenerating a section on a new machine keeps what was
    measured (each row's ``git_commit`` says where) instead of calling it pending.  :attr:`used` lists the keys
    taken from the record, for the section to say so.

    Parameters
    ----------
    csv : Path
        The committed table (absent: an empty record).
    key : str or tuple of str
        The column(s) that name a run (a run may have several rows, one per measure).
    measured : str
        A column that is empty in rows whose run had not finished when the table was written; such rows are not
        part of the record.
    """

    def __init__(self, csv: Path, key, measured: str | None = None):
        self.key = (key,) if isinstance(key, str) else tuple(key)
        self.used: list = []
        self.rows: dict = {}
        if Path(csv).is_file():
            df = pd.read_csv(csv, float_precision="round_trip")
            if not set(self.key) <= set(df.columns):  # a table of an older layout names no rows this way
                return
            for row in df.to_dict("records"):
                if measured and not _present(row.get(measured)):
                    continue
                self.rows.setdefault(self._k(tuple(row[k] for k in self.key)), []).append(row)

    def _k(self, k):
        return k[0] if len(self.key) == 1 else k

    def get(self, k) -> list[dict]:
        """The recorded rows of run ``k`` (a value, or a tuple for a multi-column key; empty if none), noted in
        :attr:`used`."""
        rows = self.rows.get(k, [])
        if rows and k not in self.used:
            self.used.append(k)
        return [dict(r) for r in rows]

    def text(self, what: str = "rows") -> list[str]:
        """A sentence for the section when rows came from the record (empty otherwise)."""
        if not self.used:
            return []
        return [
            f"{len(self.used)} {what} are kept from the committed table: their run folders are not on this machine "
            "(`runs/` is not in git), so their numbers are those measured at the commit in their `git_commit`.",
            "",
        ]


def _present(v) -> bool:
    return v is not None and not (isinstance(v, float) and math.isnan(v)) and v != ""


def run_one(
    tag: str, script: str, name: str, p: dict, workdir: Path, threads: int, only: str | None, recorded=()
) -> None:
    """Run plan entry ``p`` with ``script`` unless it is finished or ``only`` leaves it out; a disintegration
    waits for its compact.  A run in ``recorded`` (its rows are in the committed table, its folder gone) is not
    re-run unless ``only`` names it.  A failure is reported, not raised (the campaign goes on with the next run)."""
    if finished(p) is not None or (only and only not in name) or (name in recorded and not only):
        return
    if script == "disintegrate.py" and finished_with(Path(p["state"]), {}) is None:
        print(f"{name}: its compact {p['state']} is not finished; skipped", flush=True)
        return
    if interrupted():  # a queued run after Ctrl-C / SIGTERM: run_script would refuse it, so it is not announced
        raise Interrupted(f"{name} not started: the campaign was interrupted")
    print(f"[{tag}] running {name}", flush=True)
    res = run_script(script, dict(p, threads=threads), workdir / f"{name}.job", threads=threads)
    if res.returncode != 0:
        print(f"{name} failed (exit {res.returncode}); see {res.stdout_path}", flush=True)


def main(tag: str, doc: str, workdir: Path, plan, run_all, section, argv=None, jobs: bool = False) -> int:
    """``python -m campaigns.<tag> run|report|plan``: ``plan(workdir)`` lists the disintegrations, ``run_all(workdir,
    only, threads[, jobs])`` runs what is missing and returns the names still missing, ``section(workdir)`` is
    the markdown written to ``docs/validation/<tag>.md``."""
    interrupt_on_signals()
    ap = argparse.ArgumentParser(prog=f"python -m campaigns.{tag}", description=doc.splitlines()[0])
    ap.add_argument("what", choices=["run", "report", "plan"])
    ap.add_argument("--workdir", type=Path, default=workdir)
    ap.add_argument("--only", default=None, help="run only the runs whose name contains this")
    if jobs:
        ap.add_argument("--jobs", type=int, default=1, help="runs at a time (each on --threads YADE threads)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    if args.what == "plan":
        for name, p in plan(args.workdir).items():
            print(name, {k: v for k, v in p.items() if k not in ("out", "resume", "state")})
        return 0
    if args.what == "run":
        args.workdir.mkdir(parents=True, exist_ok=True)
        try:
            with owned(args.workdir, f"{tag} campaign"):
                extra = {"jobs": args.jobs} if jobs else {}
                missing = run_all(args.workdir, only=args.only, threads=args.threads, **extra)
        except RunFolderBusy as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"{len(missing)} runs still missing: {', '.join(missing) or '-'}")
    print(f"wrote {write_section(tag, section(args.workdir))}")
    return 0
