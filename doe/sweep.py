"""Run a DoE sweep: prepare its folder, run the points on a backend, track progress, collect results.

The data model (jobs, points, :func:`doe.points.expand`) is in :mod:`doe.points`, the
per-point state on disk (``status.json``, resume, failures) in :mod:`doe.state`, running
one point (:func:`doe.runner.run_point`, :func:`doe.runner.yade_runner`) in
:mod:`doe.runner`, and where the points run in :mod:`doe.backends`.  This module ties them
together: :func:`prepare` writes the sweep folder's inputs, :func:`run_sweep` runs every
point not yet completed and collects ``results.csv`` (:mod:`doe.collect`), and
:class:`Progress` reports how far it got.

Layout of a sweep folder::

    <out>/spec.toml               copy of the spec that was run
    <out>/sweep.json              the expanded points
    <out>/progress.log            one line per change: done / running / failed / queued, ETA
    <out>/progress.json           the same, current state
    <out>/points/<id>/point.json  inputs of the point (factors, formulation, z, particles, prior)
    <out>/points/<id>/status.json queued | running | done | failed (+ job, log path, error)
    <out>/points/<id>/compaction_<k>/        compact.py run folders (docs/run_format.md)
    <out>/points/<id>/disintegration/        disintegrate.py run folder
    <out>/points/<id>/<folder>.job/yade.out  the YADE process's output (the log)
    <out>/results.csv, failures.csv          from :func:`collect`

**Resume.**  Completed jobs and points are not run again, an interrupted pressure search
continues where it stopped, and a later run retries failed points (:mod:`doe.state`).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from runfolder.files import write_json, write_text
from runfolder.lock import owned
from runfolder.progress import ProgressLog

from .points import Point, expand
from .runner import Runner
from .state import STATUS, read_status, write_status

# --------------------------------------------------------------------------- progress


class Progress:
    """Sweep-wide progress: point counts and an ETA from their mean wall time, logged to ``progress.log``
    (through :class:`runfolder.progress.ProgressLog`, with percent done) and ``progress.json``.

    Parameters
    ----------
    root : Path
        Sweep folder.
    ids : list of str
        All point ids.
    slots : int
        Points that can run at once (for the ETA).
    quiet : bool
        Do not print to stdout.
    """

    def __init__(self, root, ids, slots: int, quiet: bool = False, name: str = "doe"):
        self.root = Path(root)
        self.state = {i: "queued" for i in ids}
        self.slots = max(1, slots)
        self.name = name
        self.t0 = time.time()
        self.walls: list[float] = []
        self.skipped = 0
        self._last = None
        self._last_t = 0.0
        self.log = ProgressLog(self.root / "progress.log", echo=not quiet)

    def set(self, pid: str, state: str, wall_s: float | None = None, skipped: bool = False) -> None:
        """Record a point's state; a point's wall time counts once, when it first reaches done / failed."""
        before = self.state.get(pid)
        self.state[pid] = state
        if before not in ("done", "failed"):
            if state == "done" and skipped:
                self.skipped += 1
            elif state in ("done", "failed") and wall_s:
                self.walls.append(wall_s)
        self.emit()

    def counts(self) -> dict:
        c = {s: 0 for s in STATUS}
        for s in self.state.values():
            c[s] += 1
        return c

    def fraction(self) -> float:
        """Share of the points finished (done or failed) [-]."""
        c = self.counts()
        return (c["done"] + c["failed"]) / max(1, len(self.state))

    def eta_s(self) -> float | None:
        c = self.counts()
        left = c["queued"] + c["running"]
        if not left:
            return 0.0
        if not self.walls:
            return None
        mean = sum(self.walls) / len(self.walls)
        # running points are on average half done
        return mean * (c["queued"] + 0.5 * c["running"]) / min(self.slots, left)

    def line(self) -> str:
        c = self.counts()
        skipped = f" ({self.skipped} already done)" if self.skipped else ""
        return (
            f"[{self.name}] {c['done']}/{len(self.state)} done{skipped}, {c['running']} running, "
            f"{c['failed']} failed, {c['queued']} queued"
        )

    def emit(self, force: bool = False) -> None:
        line = self.line()
        if not force and line == self._last and time.time() - self._last_t < 30:
            return
        self._last, self._last_t = line, time.time()
        self.log(line, max(self.fraction(), 1e-9), eta_s=self.eta_s())
        state = {
            "time": time.time(),
            "elapsed_s": time.time() - self.t0,
            "eta_s": self.eta_s(),
            **self.counts(),
            "total": len(self.state),
            "points": self.state,
        }
        write_json(self.root / "progress.json", state)


# --------------------------------------------------------------------------- sweep


def prepare(spec, out) -> list[Point]:
    """Expand ``spec`` and write the sweep folder's inputs (``spec.toml``, ``sweep.json``, ``point.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    points = expand(spec)
    write_text(out / "spec.toml", Path(spec.path).read_text())
    write_json(out / "sweep.json", _sweep_json(spec, points))
    for p in points:
        d = out / "points" / p.id
        d.mkdir(parents=True, exist_ok=True)
        write_json(d / "point.json", p.as_dict())
        if "formulation_toml" in p.info:  # a blend of the general factors (doe.points.blend_file)
            write_text(d / "formulation.toml", p.info["formulation_toml"])
    return points


def _sweep_json(spec, points) -> dict:
    """Contents of ``sweep.json``: the spec's name, path and stages, and the expanded points."""
    points = [p.as_dict() for p in points]
    return {"name": spec.name, "spec": str(spec.path), "stages": list(spec.stages), "points": points}


def run_sweep(
    spec,
    out,
    backend: str = "dask",
    workers: int = 2,
    scheduler: str | None = None,
    runner: Runner | None = None,
    points=None,
    quiet: bool = False,
    table_dir=None,
) -> dict:
    """Run every point of ``spec`` not yet completed; collect ``results.csv``.

    Parameters
    ----------
    spec : DoESpec
    out : path
        Sweep folder (created; reused to resume).
    backend : {"dask", "yade-batch", "local"}
        ``dask``: a local cluster of ``workers`` processes bound to 127.0.0.1, or the
        scheduler at ``scheduler``; ``yade-batch``: rounds of yade-batch tables
        (:mod:`doe.backends`); ``local``: a thread pool in this process.
    workers : int
        Points at once (dask workers, yade-batch ``-j``, threads).
    scheduler : str, optional
        ``tcp://host:port`` of a running Dask scheduler.
    runner : callable, optional
        Replaces the YADE runner (tests).
    points : list of Point, optional
        Use these instead of expanding ``spec`` again (tests break one on purpose this way).
    quiet : bool
        No progress on stdout.
    table_dir : path, optional
        Where the yade-batch backend writes its tables (default ``params/batch/doe_<name>/``).

    Returns
    -------
    dict
        ``{"done": [...], "failed": [...], "skipped": [...], "results": Path}``.
    """

    out = Path(out).resolve()
    with owned(out, "sweep"):  # one sweep process per sweep folder (runfolder.lock)
        return _run_sweep(spec, out, backend, workers, scheduler, runner, points, quiet, table_dir)


def _run_sweep(spec, out, backend, workers, scheduler, runner, points, quiet, table_dir) -> dict:
    from . import backends

    pts = prepare(spec, out) if points is None else _prepare_given(spec, out, points)
    progress = Progress(out, [p.id for p in pts], workers, quiet=quiet, name=f"doe {spec.name}")
    for p in pts:
        st = read_status(out / "points" / p.id)
        if st.get("state") == "running":  # left over from an interrupted sweep
            write_status(out / "points" / p.id, "queued", interrupted=True)
    progress.emit(force=True)
    threads, timeout = spec.threads, spec.timeout
    try:
        results = _run_backend(
            backends, backend, pts, out, progress, workers, scheduler, runner, threads, timeout, table_dir, spec
        )
    except KeyboardInterrupt:  # SIGINT / SIGTERM: the running points go back to the queue for the next run
        for p in pts:
            if read_status(out / "points" / p.id).get("state") == "running":
                write_status(out / "points" / p.id, "queued", interrupted=True)
        c = progress.counts()
        progress.log(
            f"[doe {spec.name}] interrupted: {c.get('done', 0)} done, {c.get('failed', 0)} failed; the points that "
            "were running are queued again (the same command resumes the sweep)"
        )
        progress.log.close()
        raise
    progress.emit(force=True)
    progress.log.close()
    table = collect(out, spec=spec)
    return {
        "done": sorted(r["id"] for r in results if r["state"] == "done"),
        "failed": sorted(r["id"] for r in results if r["state"] == "failed"),
        "skipped": sorted(r["id"] for r in results if r.get("skipped")),
        "results": table,
    }


def _run_backend(backends, backend, pts, out, progress, workers, scheduler, runner, threads, timeout, table_dir, spec):
    if backend == "dask":
        results = backends.run_dask(
            pts, out, progress, workers=workers, scheduler=scheduler, runner=runner, threads=threads, timeout=timeout
        )
    elif backend == "yade-batch":
        tables = table_dir or backends.default_table_dir(spec.name)
        results = backends.run_yade_batch(
            pts, out, progress, jobs=workers, threads=threads, table_dir=tables, timeout=timeout
        )
    elif backend == "local":
        results = backends.run_local(
            pts, out, progress, workers=workers, runner=runner, threads=threads, timeout=timeout
        )
    else:
        raise ValueError(f"unknown backend {backend!r}; allowed: dask, yade-batch, local")
    return results


def _prepare_given(spec, out: Path, points) -> list:
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "spec.toml", Path(spec.path).read_text())
    write_json(out / "sweep.json", _sweep_json(spec, points))
    for p in points:
        (out / "points" / p.id).mkdir(parents=True, exist_ok=True)
        write_json(out / "points" / p.id / "point.json", p.as_dict())
    return list(points)


def collect(out, spec=None) -> Path:
    """Gather every point of a sweep folder into ``results.csv`` (and ``failures.csv``); see :mod:`doe.collect`."""
    from .collect import collect as _collect

    return _collect(out, spec=spec)


def clean_point(out, point_id_: str) -> None:
    """Delete a point's folder (it will be run again by the next sweep)."""
    shutil.rmtree(Path(out) / "points" / point_id_)
