"""Where the points run: a Dask cluster, yade-batch on this machine, or a local thread pool.

Every point runs its jobs as separate ``yade -x`` processes; the backends only decide
where and how many at once.

Dask (``backend="dask"``)
    Without ``scheduler``: a ``distributed.LocalCluster`` of ``workers`` worker processes with
    one thread each, scheduler, workers and nannies bound to 127.0.0.1 and the dashboard on a
    random loopback port (nothing listens beyond loopback).  With ``scheduler="tcp://host:port"``:
    the points go to that running scheduler; its workers must see the sweep folder and the
    project at the same paths (a shared file system) and have ``yade`` installed.  Every
    YADE process is started through :mod:`launch.loopback` (its prompt and XMLRPC server
    would otherwise listen on all interfaces).  Each
    point is one task (:func:`doe.runner.run_point`); a worker that dies fails that point
    only.  SLURM clusters through dask-jobqueue: see ``docs/doe.md``.
yade-batch (``backend="yade-batch"``)
    Rounds: each round writes the next job of every unfinished point into yade-batch
    tables (``params/batch/doe_<name>/round<NN>_<script>.table`` by default; one table per
    script and parameter set), runs ``yade-batch -j N --job-threads T --log ...`` through
    :mod:`launch.loopback` (its HTTP status server and every job's servers bound to
    127.0.0.1), and reads the manifests.  A pressure search takes one round per attempt.  Each job's log is the
    same ``<folder>.job/yade.out`` as with the other backends.
local (``backend="local"``)
    A thread pool in this process (each thread waits on its ``yade`` subprocess).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path

from launch.process import YADE_SCRIPTS, batch_command, die_with_parent, table_value, terminate_running
from runfolder.files import PROJECT_ROOT, write_text

from .runner import run_point
from .state import PointRun, finish_status, point_complete, read_status, write_status


def default_table_dir(name: str) -> Path:
    """``params/batch/doe_<name>/``: where the yade-batch backend writes its tables."""
    return PROJECT_ROOT / "params" / "batch" / f"doe_{name}"


def _skip_completed(points, out, progress) -> tuple[list, list]:
    """Points already complete are marked done (status refreshed); the rest are returned to run."""
    results, todo = [], []
    for p in points:
        if point_complete(p, out):
            r = run_point(p, out)  # nothing runs: refreshes status.json / pressure_search.json
            results.append(r)
            progress.set(p.id, "done", skipped=True)
        else:
            write_status(Path(out) / "points" / p.id, "queued")
            todo.append(p)
    return results, todo


def _poll_running(todo_ids, out, progress) -> None:
    """Follow the points' ``status.json`` (written by the workers) between task completions."""
    for pid in todo_ids:
        status = read_status(Path(out) / "points" / pid)
        st = status.get("state")
        if st in ("running", "done", "failed") and progress.state.get(pid) != st:
            progress.set(pid, st, wall_s=status.get("wall_s") if st != "running" else None)


# --------------------------------------------------------------------------- local threads


def run_local(points, out, progress, workers=2, runner=None, threads=1, timeout=None) -> list[dict]:
    """Run the points in a thread pool of ``workers`` threads (each waits on its YADE processes)."""
    results, todo = _skip_completed(points, out, progress)
    pool = ThreadPoolExecutor(max_workers=workers)
    try:
        futs = {pool.submit(run_point, p, out, runner, threads, timeout): p.id for p in todo}
        pending = set(futs)
        while pending:
            done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            for f in done:
                r = _result_or_failure(f, futs[f], out)
                results.append(r)
                progress.set(r["id"], r["state"], wall_s=r.get("wall_s"))
            _poll_running([futs[f] for f in pending], out, progress)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the running points' YADE processes end with the sweep
        pool.shutdown(wait=False, cancel_futures=True)
        terminate_running()
        raise
    finally:
        pool.shutdown(wait=True)
    return results


def _result_or_failure(fut, pid, out) -> dict:
    try:
        return fut.result()
    except Exception as exc:  # noqa: BLE001 - the worker (thread or Dask process) failed outside the runner
        err = f"{type(exc).__name__}: {exc}"
        write_status(Path(out) / "points" / pid, "failed", error=err, log="")
        return {"id": pid, "state": "failed", "error": err, "wall_s": None}


# --------------------------------------------------------------------------- Dask


def local_cluster(workers: int = 2):
    """A ``distributed.LocalCluster`` on loopback only: ``workers`` processes x 1 thread,
    dashboard on 127.0.0.1:random."""
    from distributed import LocalCluster

    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address="127.0.0.1:0",
        worker_dashboard_address=None,
        silence_logs=40,  # logging.ERROR
    )


def run_dask(points, out, progress, workers=2, scheduler=None, runner=None, threads=1, timeout=None) -> list[dict]:
    """Run the points as Dask tasks, one task per point (see the module docstring)."""
    from distributed import Client

    results, todo = _skip_completed(points, out, progress)
    if not todo:
        return results
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="30s")
    else:
        cluster = local_cluster(workers)
        client = Client(cluster)
    try:
        listen = ", ".join(sorted({str(a) for a in _cluster_addresses(client)}))
        progress.log(f"[dask] scheduler {client.scheduler.address}; workers {listen}")
        token = uuid.uuid4().hex[:8]
        futs = {
            client.submit(
                run_point,
                p.as_dict(),
                str(out),
                runner,
                threads,
                timeout,
                key=f"doe-{p.id}-{token}",
                pure=False,
                retries=0,
            ): p.id
            for p in todo
        }
        pending = set(futs)
        while pending:
            done = {f for f in pending if f.done()}
            if not done:
                time.sleep(0.5)
            for f in done:
                r = _result_or_failure(f, futs[f], out)
                results.append(r)
                progress.set(r["id"], r["state"], wall_s=r.get("wall_s"))
            pending -= done
            _poll_running([futs[f] for f in pending], out, progress)
    except KeyboardInterrupt:  # end the workers' YADE processes first: closing the cluster would wait for them
        try:
            client.cancel(list(futs))
            client.run(terminate_running, 2.0)
        except Exception:  # noqa: BLE001 - the cluster may already be going down
            pass
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return results


def _cluster_addresses(client) -> list:
    try:
        return list(client.scheduler_info()["workers"])
    except Exception:  # noqa: BLE001
        return []


# --------------------------------------------------------------------------- yade-batch


def write_batch_table(path, rows: list[tuple[str, dict]], comment: str = "") -> Path:
    """A yade-batch table: ``description`` then the parameters (all rows have the same keys)."""
    names = sorted(rows[0][1])
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    lines.append("description " + " ".join(names))
    for desc, params in rows:
        if sorted(params) != names:
            raise ValueError("all rows of a yade-batch table need the same parameters")
        lines.append(f"{desc} " + " ".join(table_value(params[k]) for k in names))
    return write_text(path, "\n".join(lines) + "\n")


def run_yade_batch(points, out, progress, jobs=2, threads=1, table_dir=None, timeout=None, watcher=None) -> list[dict]:
    """Run the points in yade-batch rounds (see the module docstring).

    Parameters
    ----------
    points : list of Point
    out : Path
        Sweep folder (yade-batch runs with it as working directory; logs are
        ``points/<id>/<folder>.job/yade.out``).
    progress : doe.sweep.Progress
    jobs : int
        yade-batch ``-j`` (simultaneous jobs).
    threads : int
        ``--job-threads``.
    table_dir : Path
        Where the tables go.
    timeout : float, optional
        Per-job time limit [s]; a round is stopped after ``timeout * ceil(n / jobs)``.
    watcher : callable, optional
        Called with the yade-batch process's pid when it starts (tests check its sockets).
    """
    out = Path(out)
    table_dir = Path(table_dir or default_table_dir("sweep"))
    table_dir.mkdir(parents=True, exist_ok=True)
    results, todo = _skip_completed(points, out, progress)
    runs = {p.id: PointRun(p, out) for p in todo}
    t0 = {pid: time.time() for pid in runs}
    tasks = {}
    for pid, run in runs.items():
        t = run.next_task()
        if t is None:  # cannot happen for incomplete points, but keep the state machine honest
            results.append(finish_status(run, t0[pid], skipped=False))
            progress.set(pid, results[-1]["state"], wall_s=0.0)
        else:
            tasks[pid] = t
    rnd = 0
    while tasks:
        rnd += 1
        groups: dict[tuple, list] = {}
        for pid, t in tasks.items():
            params = {k: v for k, v in t.params.items()}
            groups.setdefault((t.script, tuple(sorted(params))), []).append((pid, t))
        for gi, ((script, _), members) in enumerate(sorted(groups.items())):
            for pid, t in members:
                runs[pid].prepare(t)
                write_status(runs[pid].dir, "running", started=t0[pid], job=t.folder, round=rnd)
                progress.set(pid, "running")
            rows = [(f"{pid}/{t.folder}.job/yade", t.params) for pid, t in members]
            table = write_batch_table(
                table_dir / f"round{rnd:02d}_{Path(script).stem}_{gi}.table",
                rows,
                comment=(
                    f"doe sweep {out}, round {rnd}: {len(rows)} {script} jobs\n"
                    "run by doe.backends.run_yade_batch (yade-batch through launch/loopback.py)"
                ),
            )
            cmd = batch_command(table, YADE_SCRIPTS / script, jobs, threads, "points/@.out")
            limit = None if timeout is None else timeout * -(-len(rows) // max(1, jobs)) + 60
            with open(out / f"yade-batch_round{rnd:02d}_{gi}.log", "w") as fh:
                proc = subprocess.Popen(
                    cmd,
                    cwd=out,
                    stdout=fh,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                    env={**os.environ, "OMP_NUM_THREADS": str(threads)},
                    preexec_fn=die_with_parent,  # a killed sweep takes yade-batch (and so its jobs) along
                )
                if watcher is not None:
                    watcher(proc.pid)
                try:
                    proc.wait(timeout=limit)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGTERM)
                    proc.wait()
                except KeyboardInterrupt:  # yade-batch's jobs are in its process group (os.system)
                    os.killpg(proc.pid, signal.SIGTERM)
                    try:
                        proc.wait(timeout=3.0)
                    except subprocess.TimeoutExpired:
                        os.killpg(proc.pid, signal.SIGKILL)
                    raise
            for pid, t in members:
                ok = runs[pid].finished(t, 0 if (t.out / "manifest.json").exists() else 1)
                if ok:
                    nxt = runs[pid].next_task()
                    if nxt is not None:
                        tasks[pid] = nxt
                        continue
                del tasks[pid]
                r = finish_status(runs[pid], t0[pid], skipped=False)
                results.append(r)
                progress.set(pid, r["state"], wall_s=r["wall_s"])
    return results


def write_manual_tables(spec, points, out_rel: str, table_dir=None) -> list[Path]:
    """Tables to run a DoE by hand with yade-batch, first compaction attempt at the prior's pressure.

    Parameters
    ----------
    spec : DoESpec
    points : list of Point
    out_rel : str
        Sweep folder as written in the tables (relative to the project root, where yade-batch is started).
    table_dir : path, optional
        Default ``params/batch/``.

    Returns
    -------
    list of Path
        ``doe_<name>_compaction.table`` and, with a disintegration stage, ``doe_<name>_disintegration.table``.
    """
    from . import pressure as pr

    table_dir = Path(table_dir or PROJECT_ROOT / "params" / "batch")
    rows_c, rows_d = [], []
    for p in points:
        job = p.jobs[0]
        s = job.search
        rel = pr.HeckelRelation(s["k"], s["A"])
        pressure = pr.next_pressure([], s["target"], rel, s["tolerance"], s["bounds"], 1).pressure
        comp_out = f"{out_rel}/points/{p.id}/compaction_1"
        rows_c.append((p.id, {**job.params, "pressure": round(pressure, -4), "out": comp_out}))
        if len(p.jobs) > 1:
            rows_d.append(
                (p.id, {**p.jobs[1].params, "state": comp_out, "out": f"{out_rel}/points/{p.id}/disintegration"})
            )
    head = (
        f"DoE '{spec.name}' ({spec.description}), generated by `python -m doe tables {Path(spec.path).name}`.\n"
        "Pressures are the Heckel prior's (doe/pressure.py), without the search: the porosities can miss the target.\n"
        "Run from the project root, compaction first, then disintegration; logs outside the tree:\n"
        f"  bin/yade-batch -j 2 --log 'runs/logs/doe_{spec.name}_@.log' "
        f"params/batch/doe_{spec.name}_compaction.table yade_scripts/compact.py\n"
        "(bin/yade-batch checks the table first and keeps yade-batch's HTTP status server and the jobs' prompts "
        "on 127.0.0.1; plain yade-batch and yade bind them to all interfaces).\n"
        "`python -m doe run` does all of this, with the pressure search, resume and collection."
    )
    paths = [write_batch_table(table_dir / f"doe_{spec.name}_compaction.table", rows_c, comment=head)]
    if rows_d:
        paths.append(
            write_batch_table(
                table_dir / f"doe_{spec.name}_disintegration.table",
                rows_d,
                comment=head.replace(
                    "compaction.table yade_scripts/compact.py", "disintegration.table yade_scripts/disintegrate.py"
                ),
            )
        )
    return paths
