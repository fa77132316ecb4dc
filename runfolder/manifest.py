"""The per-run manifest (``docs/run_format.md``): writing it, reading it, and when a finished run can be reused."""

from __future__ import annotations

import json
import platform
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from .files import PROJECT_ROOT, file_digest, write_json


def git_commit(root: Path = PROJECT_ROOT) -> str:
    """Current git commit of the project (``"unknown"`` outside a checkout), ``+dirty`` if modified."""
    try:
        sha = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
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


MANIFEST = "manifest.json"
# parameters that do not change what a run computes: a finished run that differs only in these is reused
REUSE_IGNORES = frozenset({"out", "threads", "resume", "extend", "overwrite", "keep_checkpoint"})


def load_manifest(run, required: bool = False) -> dict:
    """``manifest.json`` of a run folder: the one reader of manifests.

    Returns ``{}`` while the run has not written it (or it cannot be parsed); with ``required`` a
    missing or unreadable manifest raises ``FileNotFoundError`` / ``ValueError`` naming the file.
    """
    path = Path(run) / MANIFEST
    try:
        man = json.loads(path.read_text())
    except FileNotFoundError:
        if required:
            raise FileNotFoundError(
                f"{path}: no manifest (the run has not finished, or {Path(run)} is not a run folder)"
            ) from None
        return {}
    except (OSError, ValueError) as exc:
        if required:
            raise ValueError(f"{path}: unreadable manifest ({exc})") from None
        return {}
    if not isinstance(man, dict):
        if required:
            raise ValueError(f"{path}: not a manifest (a JSON object is expected)")
        return {}
    return man


NOT_OUTPUTS = frozenset({MANIFEST, "manifest.previous.json", "log.txt", ".lock"})
"""Files of a run folder a manifest does not vouch for: itself, the log (appended to after it) and the lock."""
NOT_OUTPUT_DIRS = frozenset({"checkpoint", "checkpoint.previous", "checkpoint.tmp", "analysis"})
"""Folders it does not vouch for: checkpoints (verified by their own checksums) and later analyses."""


def output_files(run) -> list[str]:
    """The outputs of a run folder a manifest names (relative POSIX paths, sorted): every file but
    :data:`NOT_OUTPUTS` and the contents of :data:`NOT_OUTPUT_DIRS`."""
    run = Path(run)
    out = []
    for path in sorted(run.rglob("*")):
        rel = path.relative_to(run)
        if path.is_file() and rel.parts[0] not in NOT_OUTPUT_DIRS and rel.as_posix() not in NOT_OUTPUTS:
            out.append(rel.as_posix())
    return out


def publish_manifest(run, man: dict) -> Path:
    """Write ``manifest.json`` last, naming the SHA-256 and size of every output (``files``): the run's outputs
    are then published as a set, and a folder whose named files do not match (:func:`manifest_problem`) counts
    as unfinished."""
    run = Path(run)
    man = dict(man, files={name: file_digest(run / name) for name in output_files(run)})
    return write_json(run / MANIFEST, man)


_VERIFIED: dict = {}  # (path, size, mtime_ns) -> digest already computed in this process


def _digest_cached(path: Path) -> dict:
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _VERIFIED:
        _VERIFIED[key] = file_digest(path)
    return _VERIFIED[key]


def manifest_problem(run, man: dict | None = None) -> str | None:
    """Why the files a manifest names do not match it (missing, other size, other SHA-256), else ``None``.

    A manifest written before manifests named their files (no ``files``) has nothing to check.
    """
    run = Path(run)
    man = load_manifest(run) if man is None else man
    files = man.get("files")
    if files is None:
        return None
    if not isinstance(files, dict):
        return "its files entry is not a table"
    for name, want in files.items():
        path = run / name
        if not path.is_file():
            return f"{name} is missing"
        if not isinstance(want, dict) or path.stat().st_size != want.get("bytes"):
            return f"{name} has another size than the manifest's"
        if _digest_cached(path) != want:
            return f"{name} does not match its SHA-256 in the manifest"
    return None


def finished_manifest(run) -> dict | None:
    """The manifest of a finished run (it parses, has ``kind`` and ``results``, and the files it names match
    it), else ``None``."""
    man = load_manifest(run)
    if "kind" in man and isinstance(man.get("results"), dict) and manifest_problem(run, man) is None:
        return man
    return None


def _comparable(v):
    """A parameter value as compared for reuse: paths resolved, floats to 12 digits, containers element-wise."""
    if isinstance(v, (str, Path)) and "/" in str(v):
        return str(Path(v).resolve())
    if isinstance(v, float):
        return round(v, 12)
    if isinstance(v, dict):
        return {k: _comparable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_comparable(x) for x in v]
    return v


def same_parameters(have: dict, want: dict, ignore=REUSE_IGNORES, unrecorded: str = "differs") -> bool:
    """Whether the parameters ``have`` of a run include every one of ``want`` (keys in ``ignore`` left out).

    ``unrecorded``: what a key of ``want`` that ``have`` does not record means - ``"differs"`` (the run
    predates the parameter: run again) or ``"skip"`` (not compared; the DoE's rule for older runs).
    """
    for k, v in want.items():
        if k in ignore:
            continue
        if k not in have:
            if unrecorded == "skip":
                continue
            return False
        if _comparable(have[k]) != _comparable(v):
            return False
    return True


def finished_with(run, parameters: dict, ignore=REUSE_IGNORES, unrecorded: str = "differs") -> dict | None:
    """The manifest of a finished run whose parameters include ``parameters`` (``ignore`` left out), else ``None``.

    What "this finished run can be reused" means for every driver that would start the same job again
    (validation, calibration, benchmarks, DoE, demo): a run whose files do not match its manifest
    (:func:`manifest_problem`) is not.
    """
    man = load_manifest(run)
    have = man.get("parameters")
    if not isinstance(have, dict) or not same_parameters(have, parameters, ignore, unrecorded):
        return None
    return man if manifest_problem(run, man) is None else None
