"""Running one point: the runner signature, the default YADE runner and :func:`run_point`.

:func:`run_point` takes any ``runner(script, params, workdir, threads, timeout) -> returncode``
(default :func:`yade_runner`: a ``yade -n -x`` process, parameters passed as ``run_script``
passes them, started through :mod:`launch.loopback` so that it listens on loopback only),
which is how the tests drive it without YADE.  It runs the jobs that
:class:`doe.state.PointRun` hands out, in order, and keeps the point's ``status.json``
up to date (:mod:`doe.state`).  The backends (:mod:`doe.backends`) decide where and how
many points run at once.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Callable

from .points import Point
from .state import PointRun, finish_status, write_status

Runner = Callable[[str, dict, Path, int, "float | None"], int]


def yade_runner(script: str, params: dict, workdir: Path, threads: int = 1, timeout: float | None = None) -> int:
    """The default runner: :func:`launch.process.run_script`'s return code (``TIMED_OUT`` = -9 at a time-out)."""
    from launch.process import run_script

    return run_script(script, params, workdir, threads=threads, timeout=timeout).returncode


def run_point(
    point: Point | dict, root, runner: Runner | None = None, threads: int = 1, timeout: float | None = None
) -> dict:
    """Run the jobs of one point that are not done yet, in order.

    Parameters
    ----------
    point : Point or dict
        The point (a dict as in ``sweep.json`` is accepted, for remote workers).
    root : path
        Sweep folder.
    runner : callable, optional
        ``runner(script, params, workdir, threads, timeout) -> returncode``; default :func:`yade_runner`.
    threads : int
        OpenMP threads per YADE process.
    timeout : float, optional
        Wall-time limit of one process [s].

    Returns
    -------
    dict
        ``id``, ``state`` ("done" | "failed"), ``skipped`` (nothing had to run), ``wall_s``, ``ran``
        (folders run), and for failures ``job``, ``log``, ``error``.
    """
    if isinstance(point, dict):
        point = Point.from_dict(point)
    runner = runner or yade_runner
    t0 = time.time()
    run = PointRun(point, root)
    run.dir.mkdir(parents=True, exist_ok=True)
    task = run.next_task()
    if task is None and run.complete:
        finish_status(run, t0, skipped=True)
        return {"id": point.id, "state": "done", "skipped": True, "wall_s": 0.0, "ran": []}
    write_status(run.dir, "running", started=t0, pid=os.getpid(), job=task.folder if task else None)
    while task is not None:
        write_status(run.dir, "running", started=t0, pid=os.getpid(), job=task.folder)
        run.prepare(task)
        try:
            rc = runner(task.script, task.params, task.workdir, threads, timeout)
        except Exception as exc:  # noqa: BLE001 - a runner crash fails this point only
            rc = -1
            with open(task.log, "a") as fh:
                fh.write(f"\n[doe] runner raised {type(exc).__name__}: {exc}\n")
        if not run.finished(task, rc):
            break
        task = run.next_task()
    return finish_status(run, t0, skipped=False)
