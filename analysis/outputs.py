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
import time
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


class ProgressLog:
    """Line-buffered run log with percent done and ETA, appended beside the outputs.

    The ETA extrapolates the progress made *by this process*: a run resumed
    at 80 % has its remaining time estimated from its own rate since the
    resume, not from the 80 % it inherited (which would make the ETA far too
    short).

    Parameters
    ----------
    path : path-like
        Log file; opened for appending, so a resumed run continues it.
    clock : callable, optional
        Returns the wall time [s] (``time.time``; tests pass a fake clock).
    """

    def __init__(self, path, clock=time.time):
        self.fh = open(path, "a", buffering=1)
        self.clock = clock
        self.t0 = clock()
        self.first = None  # baseline (elapsed [s], fraction [-]) of the ETA

    def eta_s(self, elapsed, fraction):
        """Remaining wall time [s] at ``fraction`` done, or None while it cannot be estimated.

        The baseline is the first progress this process reported; a fresh run
        (first fraction <= 5 %) is measured from its start instead.
        """
        if self.first is None:
            self.first = (0.0, 0.0) if fraction <= 0.05 else (elapsed, fraction)
        e0, f0 = self.first
        if fraction <= f0 or elapsed <= e0:
            return None
        return (elapsed - e0) * (1.0 - fraction) / (fraction - f0)

    def __call__(self, msg, fraction=None):
        elapsed = self.clock() - self.t0
        text = f"[{elapsed:8.1f} s] {msg}"
        if fraction is not None and fraction > 0:
            eta = self.eta_s(elapsed, fraction)
            text += f" | {100 * fraction:5.1f} % | ETA " + (f"{eta:7.0f} s" if eta is not None else "      ? s")
        print(text, flush=True)
        self.fh.write(text + "\n")

    def close(self):
        self.fh.close()
