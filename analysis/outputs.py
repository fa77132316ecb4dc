"""Run outputs: atomic writes of CSV/JSON/PNG and the per-run manifest.

Everything a run writes goes through these helpers so a crash never leaves a
half-written file: data go to a temporary file in the same folder, which is
then renamed over the target (``os.replace`` is atomic on POSIX).  Importable
inside YADE (no porespy, no matplotlib at import time).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path, suffix=None):
    """Yield a temporary path beside ``path``; rename it over ``path`` on success.

    The temporary file is removed if the block raises.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates 0600 files; give the result the permissions a plain open() would (0666 & ~umask)
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_open(path, mode="w", **kwargs):
    """Open a temporary file beside ``path`` (text UTF-8 or ``"wb"``); it replaces ``path`` on success."""
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
        kwargs.setdefault("newline", "")
    with atomic_path(path, suffix=".tmp") as tmp:
        with open(tmp, mode, **kwargs) as fh:
            yield fh


def write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json(path, obj) -> Path:
    """Write ``obj`` as indented JSON atomically."""
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def write_csv(path, frame) -> Path:
    """Write a pandas DataFrame as CSV (no index) atomically."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)
    return Path(path)


def save_figure(fig, path, dpi=150) -> Path:
    """Save a matplotlib figure as PNG atomically."""
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight")
    return Path(path)


def _json_default(o):
    try:
        import numpy as np

        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def git_commit(root: Path = PROJECT_ROOT) -> str:
    """Current git commit of the project (``"unknown"`` outside a checkout), ``+dirty`` if modified."""
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True, check=True).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def package_versions(names=("numpy", "scipy", "pandas", "matplotlib", "porespy", "scikit-image")) -> dict:
    """Installed versions of the given distributions (``None`` where absent)."""
    out = {}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = None
    return out


def manifest(kind: str, parameters: dict, *, seeds=None, dem_steps=None, wall_s=None, extra=None, commit=None) -> dict:
    """The manifest of a run: what ran, with which inputs, on what, how long.

    Parameters
    ----------
    kind : str
        Run type (``"demo"``, ``"compaction"``, ...).
    parameters : dict
        All input parameters (SI, JSON-serialisable).
    seeds : dict, optional
        Random seeds used.
    dem_steps : int, optional
        DEM steps run.
    wall_s : float, optional
        Wall time [s].
    extra : dict, optional
        Anything else (e.g. YADE version).
    commit : str, optional
        :func:`git_commit` taken when the run *started* (a long run must not record the
        commit checked out when it ends); default: now.
    """
    out = {
        "kind": kind,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "parameters": parameters,
        "seeds": seeds or {},
        "dem_steps": dem_steps,
        "wall_s": wall_s,
        "git_commit": commit if commit is not None else git_commit(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "versions": package_versions(),
    }
    if extra:
        out.update(extra)
    return out
