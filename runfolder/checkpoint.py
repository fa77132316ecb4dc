"""Checkpoints of a long disintegration run: written as a whole or not at all, verified before use.

A checkpoint is a folder ``<run>/checkpoint`` holding the YADE state, the
driver's arrays (``driver.npz``), its scalars (``driver.json``) and the time
series so far (``timeseries.csv``).  It is assembled in ``checkpoint.tmp`` and
swapped in by renames (``checkpoint`` -> ``checkpoint.previous``,
``checkpoint.tmp`` -> ``checkpoint``), so a process killed at any moment leaves
at least one complete checkpoint; the previous one is kept.  ``driver.json`` is
written last, marks a folder complete and holds the SHA-256 and size of every
other file (``checksums``).  :func:`latest_checkpoint` returns the newest
checkpoint that passes :func:`checkpoint_problem` (its files present, its
``driver.json`` readable, its checksums matching) and reports every newer one
it passed over, so a truncated or corrupted checkpoint is never resumed.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from .files import file_digest, json_default

COMPLETE_MARK = "driver.json"
FILES = ("state.yade.gz", "driver.npz", "timeseries.csv")
CANDIDATES = ("checkpoint", "checkpoint.previous", "checkpoint.old")
"""Checkpoint folders, newest first (``checkpoint.old``: the name of the previous one before checksums)."""


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_checkpoint(run_dir, save_state, arrays: dict, meta: dict, timeseries: pd.DataFrame) -> Path:
    """Write a complete checkpoint; ``save_state(path)`` saves the simulation state to ``path``."""
    run_dir = Path(run_dir)
    tmp, final, previous = run_dir / "checkpoint.tmp", run_dir / "checkpoint", run_dir / "checkpoint.previous"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_state(tmp / "state.yade.gz")
    with open(tmp / "driver.npz", "wb") as fh:
        np.savez(fh, **arrays)
    timeseries.to_csv(tmp / "timeseries.csv", index=False)
    meta = dict(meta, checksums={name: file_digest(tmp / name) for name in FILES})
    with open(tmp / COMPLETE_MARK, "w") as fh:
        json.dump(meta, fh, default=json_default, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    _fsync_dir(tmp)
    if final.exists():
        shutil.rmtree(previous, ignore_errors=True)
        os.replace(final, previous)
    os.replace(tmp, final)
    _fsync_dir(run_dir)
    shutil.rmtree(run_dir / "checkpoint.old", ignore_errors=True)
    return final


def checkpoint_problem(path) -> str | None:
    """Why the checkpoint folder ``path`` cannot be resumed, or None if it can.

    A checkpoint written before checksums (no ``checksums`` in ``driver.json``) is checked for its
    state file and a readable ``driver.json`` only, as before.
    """
    path = Path(path)
    for name in (COMPLETE_MARK, "state.yade.gz"):
        if not (path / name).is_file():
            return f"{name} missing"
    try:
        meta = json.loads((path / COMPLETE_MARK).read_text())
    except (OSError, ValueError) as exc:
        return f"{COMPLETE_MARK} unreadable ({type(exc).__name__})"
    if not isinstance(meta, dict):
        return f"{COMPLETE_MARK} is not a JSON object"
    sums = meta.get("checksums")
    if sums is None:
        return None
    for name in FILES:
        want = sums.get(name) if isinstance(sums, dict) else None
        if not (path / name).is_file():
            return f"{name} missing"
        if not isinstance(want, dict) or file_digest(path / name) != want:
            return f"{name} does not match its checksum"
    return None


def latest_checkpoint(run_dir, report=None) -> Path | None:
    """The newest checkpoint folder of a run that passes :func:`checkpoint_problem`, or None.

    ``report(path, problem)`` is called for every existing newer checkpoint passed over.
    """
    run_dir = Path(run_dir)
    for name in CANDIDATES:
        p = run_dir / name
        if not p.exists():
            continue
        problem = checkpoint_problem(p)
        if problem is None:
            return p
        if report is not None:
            report(p, problem)
    return None


def read_checkpoint(path) -> tuple[dict, dict, pd.DataFrame]:
    """``(arrays, meta, timeseries)`` of a checkpoint folder."""
    path = Path(path)
    with np.load(path / "driver.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads((path / COMPLETE_MARK).read_text())
    meta.pop("checksums", None)  # the checkpoint's own bookkeeping, not the driver's
    ts = pd.read_csv(path / "timeseries.csv")
    return arrays, meta, ts
