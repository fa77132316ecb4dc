"""The state of a point on disk: ``status.json``, reusable run folders and the job state machine.

Files of a point (``<out>/points/<id>/``)::

    status.json            queued | running | done | failed (+ job, log path, error)
    pressure_search.json   the attempts of a pressure search and the accepted one
    <folder>/              the jobs' run folders; <folder>.job/yade.out their logs

**Resume.**  A job whose folder holds a valid manifest (``manifest.json`` parses and has
``kind`` and ``results``) with the same parameters is not run again (:func:`reusable`);
a point whose jobs are all done is skipped (:func:`point_complete`).  The pressure search
replays its attempts from their manifests (:class:`PointRun`), so an interrupted search
continues where it stopped.

**Failures.**  A job that exits non-zero or leaves no valid manifest marks its point
``failed`` (``status.json`` names the job, the return code and the log file, see
:func:`finish_status`); the sweep goes on with the other points.  A later run retries
failed points.

Nothing here starts a process: :mod:`doe.runner` and :mod:`doe.backends` run the
:class:`Task` objects that :meth:`PointRun.next_task` hands out.
"""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from runfolder.files import write_json
from runfolder.manifest import finished_manifest, same_parameters

from . import pressure as pr
from .points import Job, Point

STATUS = ("queued", "running", "done", "failed")


# --------------------------------------------------------------------------- manifests


def reusable(folder, params: dict) -> dict | None:
    """The manifest of a finished run in ``folder`` made with ``params`` (the DoE compares only what it recorded)."""
    man = finished_manifest(folder)
    if man is not None and same_parameters(man.get("parameters") or {}, params, unrecorded="skip"):
        return man
    return None


# --------------------------------------------------------------------------- point state machine


@dataclass
class Task:
    """A job instance to run: folder, parameters (with ``out``), where the log goes."""

    point: str
    job: str
    folder: str
    script: str
    params: dict
    out: Path
    workdir: Path

    @property
    def log(self) -> Path:
        return self.workdir / "yade.out"


class PointRun:
    """Replays and advances one point: which job comes next, given what is on disk.

    Parameters
    ----------
    point : Point
    root : Path
        The sweep folder (the point lives in ``root/points/<id>``).
    """

    def __init__(self, point: Point, root):
        self.point = point
        self.dir = Path(root) / "points" / point.id
        self.accepted: dict[str, Path] = {}
        self.search_log: dict[str, list] = {}
        self.failed: dict | None = None
        self.ran: list[str] = []

    def _task(self, job: Job, folder: str, params: dict) -> Task:
        out = self.dir / folder
        p = dict(params)
        p["out"] = str(out)
        return Task(self.point.id, job.name, folder, job.script, p, out, self.dir / f"{folder}.job")

    def next_task(self) -> Task | None:
        """The next job to run, or ``None`` when the point is finished (or has failed)."""
        if self.failed:
            return None
        for job in self.point.jobs:
            if job.name in self.accepted:
                continue
            params = dict(job.params)
            for key, dep in job.needs.items():
                params[key] = str(self.accepted[dep])
            if "formulation_file" in params and not Path(params["formulation_file"]).is_absolute():
                params["formulation_file"] = str(self.dir / params["formulation_file"])  # a blend's, in the point
            if job.search is None:
                task = self._task(job, job.name, params)
                if reusable(task.out, params) is not None:
                    self.accepted[job.name] = task.out
                    continue
                return task
            # pressure search: replay attempts on disk, then decide
            s = job.search
            rel = pr.HeckelRelation(s["k"], s["A"], s.get("relation_source", ""))
            history, folders, k = [], [], 1
            while True:
                step = pr.next_pressure(history, s["target"], rel, s["tolerance"], s["bounds"], s["max_compactions"])
                if step.done:
                    best = folders[step.best]
                    self.accepted[job.name] = best
                    self.search_log[job.name] = [
                        {"attempt": i + 1, "folder": f.name, "pressure_Pa": p, "porosity": e}
                        for i, ((p, e), f) in enumerate(zip(history, folders))
                    ] + [{"status": step.status, "accepted": best.name}]
                    break
                task = self._task(job, f"{job.name}_{k}", {**params, "pressure": step.pressure})
                man = reusable(task.out, task.params)
                if man is None:
                    return task
                history.append((float(man["parameters"]["pressure"]), pr.porosity_of(man, s.get("measure", "voxel"))))
                folders.append(task.out)
                k += 1
        return None

    def finished(self, task: Task, returncode: int) -> bool:
        """Record a job's outcome; ``False`` (and :attr:`failed` set) when it failed."""
        self.ran.append(task.folder)
        man = finished_manifest(task.out)
        if returncode == 0 and man is not None:
            return True
        why = f"exit code {returncode}" if returncode != 0 else "no valid manifest.json written"
        self.failed = {
            "job": task.job,
            "folder": task.folder,
            "returncode": returncode,
            "error": why,
            "log": str(task.log),
            "log_tail": _tail(task.log),
        }
        return False

    def prepare(self, task: Task) -> None:
        """Before running a task: move a stale manifest aside so a crash cannot leave it looking valid."""
        stale = task.out / "manifest.json"
        if stale.exists():
            os.replace(stale, task.out / "manifest.stale.json")
        task.workdir.mkdir(parents=True, exist_ok=True)

    @property
    def complete(self) -> bool:
        return not self.failed and all(j.name in self.accepted for j in self.point.jobs)


def _tail(path, n=20) -> str:
    try:
        lines = Path(path).read_text(errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join(lines[-n:])


# --------------------------------------------------------------------------- status.json


def write_status(point_dir: Path, state: str, **extra) -> None:
    """``status.json`` of a point (atomic)."""
    assert state in STATUS
    status = {"state": state, "time": time.time(), "host": socket.gethostname(), **extra}
    write_json(Path(point_dir) / "status.json", status)


def read_status(point_dir: Path) -> dict:
    """``status.json`` of a point; ``{"state": "queued"}`` when it is missing or unreadable."""
    try:
        return json.loads((Path(point_dir) / "status.json").read_text())
    except (OSError, ValueError):
        return {"state": "queued"}


def point_complete(point: Point, root) -> bool:
    """Whether every job of ``point`` is done with a valid manifest (nothing needs running)."""
    run = PointRun(point, root)
    return run.next_task() is None and run.complete


def finish_status(run: PointRun, t0: float, skipped: bool) -> dict:
    """Write the final ``status.json`` (and ``pressure_search.json``) of a point run started at ``t0``.

    Parameters
    ----------
    run : PointRun
        The point's state machine after its last job (or after replaying a complete point).
    t0 : float
        When the run started (``time.time()``).
    skipped : bool
        Nothing had to run; a ``done`` status keeps the wall time of the run that did the work.

    Returns
    -------
    dict
        ``id``, ``skipped``, ``wall_s``, ``ran``, ``state`` ("done" | "failed") and, for
        failures, the job, folder, return code, error, log and log tail.
    """
    wall = time.time() - t0
    res = {"id": run.point.id, "skipped": skipped, "wall_s": wall, "ran": run.ran}
    if run.search_log:
        write_json(run.dir / "pressure_search.json", run.search_log)
    if run.failed:
        write_status(run.dir, "failed", wall_s=wall, **run.failed)
        return {**res, "state": "failed", **run.failed}
    if skipped:  # keep the wall time of the run that did the work
        wall = read_status(run.dir).get("wall_s", wall) if read_status(run.dir).get("state") == "done" else wall
    accepted = {k: str(v) for k, v in run.accepted.items()}
    write_status(run.dir, "done", wall_s=wall, skipped=skipped, accepted=accepted)
    return {**res, "state": "done"}
