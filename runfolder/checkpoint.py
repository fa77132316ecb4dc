"""Checkpoints of a long disintegration run: written as a whole or not at all.

A checkpoint is a folder ``<run>/checkpoint`` holding the YADE state, the
driver's arrays (``driver.npz``), its scalars (``driver.json``) and the time
series so far (``timeseries.csv``).  It is assembled in ``checkpoint.tmp`` and
swapped in by renames (``checkpoint`` -> ``checkpoint.old``, ``checkpoint.tmp``
-> ``checkpoint``, then the old one is removed), so a process killed at any
moment leaves at least one complete checkpoint; ``driver.json`` is written
last and marks a folder complete.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from .files import json_default

COMPLETE_MARK = "driver.json"


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_checkpoint(run_dir, save_state, arrays: dict, meta: dict, timeseries: pd.DataFrame) -> Path:
    """Write a complete checkpoint; ``save_state(path)`` saves the simulation state to ``path``."""
    run_dir = Path(run_dir)
    tmp, final, old = run_dir / "checkpoint.tmp", run_dir / "checkpoint", run_dir / "checkpoint.old"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_state(tmp / "state.yade.gz")
    with open(tmp / "driver.npz", "wb") as fh:
        np.savez(fh, **arrays)
    timeseries.to_csv(tmp / "timeseries.csv", index=False)
    with open(tmp / COMPLETE_MARK, "w") as fh:
        json.dump(meta, fh, default=json_default, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    _fsync_dir(tmp)
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
    os.replace(tmp, final)
    _fsync_dir(run_dir)
    shutil.rmtree(old, ignore_errors=True)
    return final


def latest_checkpoint(run_dir) -> Path | None:
    """The newest complete checkpoint folder of a run, or None."""
    run_dir = Path(run_dir)
    for name in ("checkpoint", "checkpoint.old"):
        p = run_dir / name
        if (p / COMPLETE_MARK).is_file() and (p / "state.yade.gz").is_file():
            return p
    return None


def read_checkpoint(path) -> tuple[dict, dict, pd.DataFrame]:
    """``(arrays, meta, timeseries)`` of a checkpoint folder."""
    path = Path(path)
    with np.load(path / "driver.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads((path / COMPLETE_MARK).read_text())
    ts = pd.read_csv(path / "timeseries.csv")
    return arrays, meta, ts
