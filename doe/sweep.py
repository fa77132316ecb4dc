"""Expand a DoE into points, run them (skipping completed ones), track progress, collect results.

A **point** is one level combination; it is an ordered list of jobs, each a YADE
script with its parameters (compaction, then disintegration).  A compaction job
may carry a pressure *search* (:mod:`doe.pressure`): it is then run as attempts
``compaction_1``, ``compaction_2``, ... until the porosity is on target, and the
accepted attempt's folder becomes the disintegration's ``state``.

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

**Resume.**  A job whose folder holds a valid manifest (``manifest.json`` parses and has
``kind`` and ``results``) with the same parameters is not run again; a point whose jobs
are all done is skipped.  The pressure search replays its attempts from their manifests,
so an interrupted search continues where it stopped.

**Failures.**  A job that exits non-zero or leaves no valid manifest marks its point
``failed`` (``status.json`` names the job, the return code and the log file); the sweep
goes on with the other points.  A later run retries failed points.

The point runner is generic: :func:`run_point` takes any ``runner(script, params,
workdir, threads, timeout) -> returncode`` (default :func:`yade_runner`: a ``yade -n -x``
process, parameters passed as ``run_script`` passes them, started through
:mod:`launch.loopback` so that it listens on loopback only), which is how the tests drive
it without YADE.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import shutil
import socket
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

from runfolder.files import write_json, write_text
from runfolder.manifest import finished_manifest, same_parameters

from . import pressure as pr

STATUS = ("queued", "running", "done", "failed")


# --------------------------------------------------------------------------- model

@dataclass
class Job:
    """One YADE script run of a point.

    Attributes
    ----------
    name : str
        ``"compaction"`` or ``"disintegration"`` (folder name; attempts append ``_<k>``).
    script : str
        File in ``yade_scripts/``.
    params : dict
        ``readParamsFromTable`` parameters (SI), without ``out``.
    search : dict or None
        Pressure search: ``target`` [-], ``tolerance`` [-], ``max_compactions``,
        ``bounds`` [Pa], ``k`` [1/Pa], ``A`` [-], ``relation_source``, ``measure``.
    needs : dict
        Parameter -> name of an earlier job whose accepted folder it receives (``{"state": "compaction"}``).
    """

    name: str
    script: str
    params: dict
    search: dict | None = None
    needs: dict = field(default_factory=dict)


@dataclass
class Point:
    """One DoE point: its factor levels, derived inputs and jobs."""

    id: str
    factors: dict
    info: dict
    jobs: list

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Point":
        return cls(d["id"], d["factors"], d["info"], [Job(**j) for j in d["jobs"]])


def _pct(x: float) -> str:
    s = f"{100 * x:.4f}".rstrip("0").rstrip(".")
    return s.replace(".", "p")


def point_id(factors: dict, varying=("scheme", "seed")) -> str:
    """Folder name of a point, e.g. ``e15_c5`` (``_quasistatic``, ``_s2`` when scheme / seed vary)."""
    s = f"e{_pct(factors['eps0'])}_c{_pct(factors['c_ccs'])}"
    if "scheme" in factors and "scheme" in varying:
        s += f"_{factors['scheme']}"
    if "seed" in factors and "seed" in varying:
        s += f"_s{factors['seed']}"
    return s


def _split_counts(weights: dict, total: int) -> dict:
    """Largest-remainder split of ``total`` spheres in the ratio ``weights`` (at least one each)."""
    s = sum(weights.values())
    raw = {m: total * w / s for m, w in weights.items()}
    out = {m: max(1, int(math.floor(v))) for m, v in raw.items()}
    rest = total - sum(out.values())
    for m in sorted(raw, key=lambda m: raw[m] - math.floor(raw[m]), reverse=True)[: max(rest, 0)]:
        out[m] += 1
    return out


def particle_counts(formulation: str, eps0: float, scale: float = 1.0, total: int | None = None) -> dict:
    """Spheres per material of a DoE tablet: the Table 5.4 rule at ``eps0`` (Appendix A.2), scaled.

    Parameters
    ----------
    formulation : str
        Formulation name.
    eps0 : float
        Target porosity [-] (the thesis's counts follow the tablet's porosity).
    scale : float
        Fraction of the thesis counts (ignored when ``total`` is given).
    total : int, optional
        Fixed number of spheres, split in the same ratio.
    """
    import compaction
    import params

    form = params.load_formulation(formulation)
    mats = params.load_materials()
    dens = {m: mats[m].true_density for m in form.components}
    mean_r = {m: params.dem_d50(m) / 2 for m in form.components}
    full = compaction.particle_counts(form.components, dens, mean_r, eps0)
    if total is not None:
        return _split_counts(full, total)
    return {m: max(1, int(round(n * scale))) for m, n in full.items()}


def expand(spec) -> list[Point]:
    """All points of the full-factorial design of ``spec``, in a fixed order (eps0, c_ccs, scheme, seed)."""
    from .spec import formulation_for
    from .zfactor import resolve

    f = spec.factors
    names = [k for k in ("eps0", "c_ccs", "scheme", "seed") if k in f]
    points = []
    for combo in itertools.product(*(f[k] for k in names)):
        levels = dict(zip(names, combo))
        eps0, c = levels["eps0"], levels["c_ccs"]
        form = formulation_for(c, eps0)
        counts = particle_counts(form, eps0, spec.scale, spec.particles)
        seed = levels.get("seed", spec.seed)
        comp = {"formulation": form, "n_particles": counts, "seed": seed, "threads": spec.threads}
        if spec.die_radius is not None:
            comp["die_radius"] = spec.die_radius
        else:
            comp["scale"] = spec.scale
        comp.update(spec.compaction)
        rel = pr.family_relation(form, spec.pressure["prior"], sum(counts.values()), target=eps0)
        search = {
            "target": eps0,
            "tolerance": spec.pressure["tolerance"],
            "max_compactions": spec.pressure["max_compactions"],
            "bounds": list(spec.pressure["bounds"]),
            "k": rel.k,
            "A": rel.A,
            "relation_source": rel.source,
            "measure": spec.pressure["porosity_measure"],
        }
        jobs = [Job("compaction", "compact.py", comp, search=search)]
        z, z_method = resolve(spec.z["source"], eps0, c, spec.z["value"])
        info = {"formulation": form, "particles": counts, "z": z, "z_method": z_method, "pressure_prior_Pa": float(rel.pressure_for(eps0)), "pressure_relation": rel.source}
        if "disintegration" in spec.stages:
            dis = dict(spec.disintegration)
            dis.update({"z": z, "z_source": "given", "threads": spec.threads})
            if "scheme" in levels:
                dis["scheme"] = levels["scheme"]
            jobs.append(Job("disintegration", "disintegrate.py", dis, needs={"state": "compaction"}))
        varying = [k for k in ("scheme", "seed") if k in f and len(f[k]) > 1]
        points.append(Point(point_id(levels, varying), levels, info, jobs))
    return points


# --------------------------------------------------------------------------- manifests

def reusable(folder, params: dict) -> dict | None:
    """The manifest of a finished run in ``folder`` made with ``params`` (the DoE compares only what it recorded)."""
    man = finished_manifest(folder)
    return man if man is not None and same_parameters(man.get("parameters") or {}, params, unrecorded="skip") else None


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
                        {"attempt": i + 1, "folder": f.name, "pressure_Pa": p, "porosity": e} for i, ((p, e), f) in enumerate(zip(history, folders))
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
        self.failed = {"job": task.job, "folder": task.folder, "returncode": returncode, "error": why, "log": str(task.log), "log_tail": _tail(task.log)}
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


def write_status(point_dir: Path, state: str, **extra) -> None:
    """``status.json`` of a point (atomic)."""
    assert state in STATUS
    write_json(Path(point_dir) / "status.json", {"state": state, "time": time.time(), "host": socket.gethostname(), **extra})


def read_status(point_dir: Path) -> dict:
    try:
        return json.loads((Path(point_dir) / "status.json").read_text())
    except (OSError, ValueError):
        return {"state": "queued"}


def point_complete(point: Point, root) -> bool:
    """Whether every job of ``point`` is done with a valid manifest (nothing needs running)."""
    run = PointRun(point, root)
    return run.next_task() is None and run.complete


# --------------------------------------------------------------------------- running one point

Runner = Callable[[str, dict, Path, int, "float | None"], int]


def yade_runner(script: str, params: dict, workdir: Path, threads: int = 1, timeout: float | None = None) -> int:
    """The default runner: :func:`launch.process.run_script`'s return code (``TIMED_OUT`` = -9 at a time-out)."""
    from launch.process import run_script

    return run_script(script, params, workdir, threads=threads, timeout=timeout).returncode


def run_point(point: Point | dict, root, runner: Runner | None = None, threads: int = 1, timeout: float | None = None) -> dict:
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
        _finish_status(run, t0, skipped=True)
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
    return _finish_status(run, t0, skipped=False)


def _finish_status(run: PointRun, t0: float, skipped: bool) -> dict:
    wall = time.time() - t0
    res = {"id": run.point.id, "skipped": skipped, "wall_s": wall, "ran": run.ran}
    if run.search_log:
        write_json(run.dir / "pressure_search.json", run.search_log)
    if run.failed:
        write_status(run.dir, "failed", wall_s=wall, **run.failed)
        return {**res, "state": "failed", **run.failed}
    if skipped:  # keep the wall time of the run that did the work
        wall = read_status(run.dir).get("wall_s", wall) if read_status(run.dir).get("state") == "done" else wall
    write_status(run.dir, "done", wall_s=wall, skipped=skipped, accepted={k: str(v) for k, v in run.accepted.items()})
    return {**res, "state": "done"}


# --------------------------------------------------------------------------- progress

class Progress:
    """Sweep-wide progress: counts, elapsed time and ETA, to ``progress.log``, ``progress.json`` and stdout.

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
        self.quiet = quiet
        self.name = name
        self.t0 = time.time()
        self.walls: list[float] = []
        self.skipped = 0
        self._last = None
        self._last_t = 0.0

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
        eta = self.eta_s()
        eta_txt = "?" if eta is None else _hms(eta)
        skipped = f" ({self.skipped} already done)" if self.skipped else ""
        return (
            f"[{self.name}] {c['done']}/{len(self.state)} done{skipped}, {c['running']} running, {c['failed']} failed, "
            f"{c['queued']} queued | elapsed {_hms(time.time() - self.t0)} | ETA {eta_txt}"
        )

    def emit(self, force: bool = False) -> None:
        line = self.line()
        key = line.split("|")[0]
        if not force and key == self._last and time.time() - self._last_t < 30:
            return
        self._last, self._last_t = key, time.time()
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        with open(self.root / "progress.log", "a") as fh:
            fh.write(f"{stamp} {line}\n")
        write_json(self.root / "progress.json", {"time": time.time(), "elapsed_s": time.time() - self.t0, "eta_s": self.eta_s(), **self.counts(), "total": len(self.state), "points": self.state})
        if not self.quiet:
            print(line, flush=True)


def _hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


# --------------------------------------------------------------------------- sweep

def prepare(spec, out) -> list[Point]:
    """Expand ``spec`` and write the sweep folder's inputs (``spec.toml``, ``sweep.json``, ``point.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    points = expand(spec)
    write_text(out / "spec.toml", Path(spec.path).read_text())
    write_json(out / "sweep.json", {"name": spec.name, "spec": str(spec.path), "stages": list(spec.stages), "points": [p.as_dict() for p in points]})
    for p in points:
        d = out / "points" / p.id
        d.mkdir(parents=True, exist_ok=True)
        write_json(d / "point.json", p.as_dict())
    return points


def load_points(out) -> list[Point]:
    """The points of an existing sweep folder (``sweep.json``)."""
    return [Point.from_dict(d) for d in json.loads((Path(out) / "sweep.json").read_text())["points"]]


def run_sweep(spec, out, backend: str = "dask", workers: int = 2, scheduler: str | None = None, runner: Runner | None = None, points=None, quiet: bool = False, table_dir=None) -> dict:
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
    from . import backends

    out = Path(out).resolve()
    pts = prepare(spec, out) if points is None else _prepare_given(spec, out, points)
    progress = Progress(out, [p.id for p in pts], workers, quiet=quiet, name=f"doe {spec.name}")
    for p in pts:
        st = read_status(out / "points" / p.id)
        if st.get("state") == "running":  # left over from an interrupted sweep
            write_status(out / "points" / p.id, "queued", interrupted=True)
    progress.emit(force=True)
    if backend == "dask":
        results = backends.run_dask(pts, out, progress, workers=workers, scheduler=scheduler, runner=runner, threads=spec.threads, timeout=spec.timeout)
    elif backend == "yade-batch":
        results = backends.run_yade_batch(pts, out, progress, jobs=workers, threads=spec.threads, table_dir=table_dir or backends.default_table_dir(spec.name), timeout=spec.timeout)
    elif backend == "local":
        results = backends.run_local(pts, out, progress, workers=workers, runner=runner, threads=spec.threads, timeout=spec.timeout)
    else:
        raise ValueError(f"unknown backend {backend!r}; allowed: dask, yade-batch, local")
    progress.emit(force=True)
    table = collect(out, spec=spec)
    return {
        "done": sorted(r["id"] for r in results if r["state"] == "done"),
        "failed": sorted(r["id"] for r in results if r["state"] == "failed"),
        "skipped": sorted(r["id"] for r in results if r.get("skipped")),
        "results": table,
    }


def _prepare_given(spec, out: Path, points) -> list:
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "spec.toml", Path(spec.path).read_text())
    write_json(out / "sweep.json", {"name": spec.name, "spec": str(spec.path), "stages": list(spec.stages), "points": [p.as_dict() for p in points]})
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
