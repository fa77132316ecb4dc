"""Reading run folders as ``docs/run_format.md`` defines them (compaction and disintegration).

Readers only: every function takes a run folder and returns numpy arrays,
pandas tables or plain dicts, never YADE objects.  A snapshot is returned as a
plain ``dict`` of the arrays stored in ``snapshots/snap_NNNN.npz`` (SI units,
names as in the contract).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .manifest import load_manifest

SNAPSHOT_DIR = "snapshots"
ANALYSIS_DIR = "analysis"


def run_kind(run) -> str:
    """``"disintegration"``, ``"compaction"`` or ``"unknown"`` (from the manifest, else from the files present)."""
    run = Path(run)
    kind = load_manifest(run).get("kind")
    if kind:
        return str(kind)
    if (run / "timeseries.csv").exists():
        return "disintegration"
    if (run / "compaction.csv").exists():
        return "compaction"
    return "unknown"


def load_timeseries(run) -> pd.DataFrame:
    """``timeseries.csv`` of a disintegration run, one row per update, sorted by ``time_s``."""
    df = pd.read_csv(Path(run) / "timeseries.csv")
    return df.sort_values("time_s", kind="stable").reset_index(drop=True)


def load_compaction(run) -> pd.DataFrame:
    """``compaction.csv`` of a compaction run."""
    return pd.read_csv(Path(run) / "compaction.csv")


def snapshot_index(run) -> pd.DataFrame:
    """``snapshots/index.csv`` (``snapshot, time_s, front_depth_m, file``) with ``path`` resolved, sorted by time.

    An empty table (same columns) if the run wrote no snapshots.
    """
    run = Path(run)
    path = run / SNAPSHOT_DIR / "index.csv"
    cols = ["snapshot", "time_s", "front_depth_m", "file", "path"]
    if not path.exists():
        return pd.DataFrame(columns=cols)
    idx = pd.read_csv(path)

    def resolve(name):
        p = Path(str(name))
        if p.is_absolute():
            return str(p)
        for cand in (run / SNAPSHOT_DIR / p, run / p):
            if cand.exists():
                return str(cand)
        return str(run / SNAPSHOT_DIR / p)

    idx["path"] = [resolve(f) for f in idx["file"]]
    return idx.sort_values("time_s", kind="stable").reset_index(drop=True)[cols]


def load_snapshot(path) -> dict:
    """Arrays of one snapshot NPZ as a dict (0-d arrays become Python floats/ints)."""
    with np.load(path, allow_pickle=False) as npz:
        out = {}
        for k in npz.files:
            v = npz[k]
            out[k] = v.item() if v.ndim == 0 else v
    return out


def nearest_snapshot(index: pd.DataFrame, time_s: float) -> int:
    """Row of ``index`` whose ``time_s`` is nearest ``time_s`` (first on ties)."""
    if index.empty:
        raise ValueError("the run has no snapshots")
    return int(np.argmin(np.abs(index["time_s"].to_numpy(float) - float(time_s))))


def has_cells(snapshot: dict) -> bool:
    """Whether a snapshot carries triangulation cells (``cell_centre_m`` with at least one cell)."""
    c = snapshot.get("cell_centre_m")
    return c is not None and np.asarray(c).size > 0


def compaction_folder(run) -> Path | None:
    """Compaction run folder a disintegration run started from (manifest ``compaction.path``), if it exists.

    A relative path is tried against the run folder, its parents and the working directory.
    """
    run = Path(run)
    comp = load_manifest(run).get("compaction") or {}
    p = comp.get("path") if isinstance(comp, dict) else comp
    if not p:
        return None
    p = Path(p)
    for cand in [p] + [base / p for base in (run, *run.parents, Path.cwd())]:
        if (cand / "compaction.csv").exists():
            return cand
    return None
