"""A formulation file through compaction, disintegration and the report (``python -m tablet run``).

Stages, each a run folder under ``--out``: ``compact/`` (``yade_scripts/compact.py`` with
``formulation_file``), ``disintegrate/`` (``yade_scripts/disintegrate.py`` on it), ``report.html``.  A
finished stage with the same parameters is reused; an interrupted one is resumed (``resume = 1``).
Everything is checked before the first YADE process starts: the file
(:func:`params.load_formulation_file`), its ``[run]`` table and the options against the two drivers'
declared parameters, and the front (a power law or a z for the model, or a regression that covers the blend).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

import params
from compaction import config as compaction_config
from compaction.pressure_search import HeckelRelation, local_or_global, next_pressure, read_prior
from disintegration import config as disintegration_config
from launch.process import run_script
from params import ParameterError
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import finished_with, load_manifest

PRIOR = PROJECT_ROOT / "docs" / "validation" / "compaction.csv"
"""Measured compactions whose pure-PH101 rows give the Heckel prior of the pressure search (as the DoE's)."""
SEARCH = {"tolerance": 0.005, "max_compactions": 5, "bounds": (20e6, 1000e6)}
"""Pressure search for a target porosity inside the tablet: within 0.5 points, at most five compactions, 20-1000 MPa
(the DoE's defaults, ``doe/spec.py``)."""

DEFAULT_SCALE = 0.1
"""Share of the Appendix A.2 particle counts (about 1,100-1,300 spheres, the thesis's thickness): minutes per
formulation here (``docs/formulations.md``)."""

SET_BY_TABLET = {"formulation", "formulation_file", "state", "out", "resume", "extend", "overwrite"}
"""Parameters ``python -m tablet`` sets itself."""


def split_run_settings(path, settings: dict) -> tuple[dict, dict]:
    """The ``[run]`` table as (compaction, disintegration) parameters.

    A key only one driver declares goes to it; ``threads`` to both; a key both declare (``dt_safety``,
    ``relax_tol``, ``voxel_resolution``, ...) must sit in ``[run.compaction]`` or ``[run.disintegration]``.
    """
    c_keys, d_keys = set(compaction_config.DEFAULTS), set(disintegration_config.DEFAULTS)
    comp, dis = {}, {}
    for k, v in settings.items():
        if k in ("compaction", "disintegration") and isinstance(v, dict):
            keys, target = (c_keys, comp) if k == "compaction" else (d_keys, dis)
            for kk, vv in v.items():
                if kk not in keys or kk in SET_BY_TABLET:
                    raise ParameterError(
                        f"{path}: run.{k}.{kk} = {vv!r}: not a {k} parameter one may set here; allowed: "
                        f"{', '.join(sorted(keys - SET_BY_TABLET))}"
                    )
                target[kk] = vv
            continue
        if k in SET_BY_TABLET:
            raise ParameterError(f"{path}: run.{k} = {v!r}: set by python -m tablet; allowed: leave it out")
        if k == "threads":
            comp[k] = dis[k] = v
        elif k in c_keys and k in d_keys:
            raise ParameterError(
                f"{path}: run.{k} = {v!r}: both the compaction and the disintegration have it; allowed: "
                f"[run.compaction] or [run.disintegration]"
            )
        elif k in c_keys:
            comp[k] = v
        elif k in d_keys:
            dis[k] = v
        else:
            raise ParameterError(
                f"{path}: run.{k} = {v!r}: unknown run parameter; allowed: a parameter of compaction/config.py or "
                "disintegration/config.py"
            )
    return comp, dis


@dataclass(frozen=True)
class Plan:
    """What :func:`run_formulation` will run: the checked parameters of both stages."""

    file: Path
    name: str
    out: Path
    compaction: dict
    disintegration: dict
    warnings: tuple
    files: dict
    target_porosity: float | None = None  # the file gives no pressure: search it (SEARCH)
    relation: HeckelRelation | None = field(default=None, compare=False)


def plan(file, out, overrides: dict | None = None, compaction_only: bool = False) -> Plan:
    """Check a formulation file and its run settings; raises :class:`params.ParameterError` before anything runs.

    ``overrides`` (the command line's) take precedence over the file's ``[run]`` table.  The file is laid over
    the library only while it is checked (each YADE process lays it over its own).  ``compaction_only``: only
    the compaction is planned and checked (``disintegration`` is empty), for a file that has no liquid front
    yet - the ``calibrate-z`` command makes one from a measured curve.
    """
    try:
        return _plan(file, out, overrides, compaction_only)
    finally:
        params.clear_formulation_file()


def _plan(file, out, overrides, compaction_only=False):
    ff = params.load_formulation_file(file)
    comp, dis = split_run_settings(ff.path, {**dict(ff.run), **(overrides or {})})
    out = Path(out).resolve()
    comp = dict({"scale": DEFAULT_SCALE}, **comp, formulation_file=str(ff.path), out=str(out / "compact"))
    target, relation = None, None
    if not math.isfinite(ff.formulation.pressure) and "pressure" not in comp:
        target = ff.formulation.porosity
        prior = read_prior(PRIOR)
        ph101 = prior[prior.formulation.str.fullmatch(r"PH101_e\d+")]
        relation = local_or_global(ph101.pressure_Pa, ph101.porosity, f"PH101 in {PRIOR.name}", target)
        comp["pressure"] = next_pressure([], target, relation, **SEARCH).pressure  # the first try, checked below
    try:
        compaction_config.validate(dict(comp))  # the whole compaction, with the file laid over the library
    except ParameterError as exc:
        raise ParameterError(f"{ff.path} [run]: {exc}") from None
    name = ff.formulation.name
    if compaction_only:
        return Plan(ff.path, name, out, comp, {}, tuple(ff.warnings), dict(ff.files), target, relation)
    liq = params.load_liquid()
    mode = dis.get("liquid_mode") or ("power_law" if name in liq.power_law else "model")
    dis["liquid_mode"] = mode
    warnings = list(ff.warnings)
    if mode == "model" and name not in liq.z_calibrated and "z" not in dis and "z_source" not in dis:
        dis["z_source"] = "regression"  # no z in the file: the section 6.3.1 regressions, where they cover the blend
        warnings.append(f"{name}: no z given; the section 6.3.1 regression for PH101 / PH101+CCS tablets used")
    try:
        checked = disintegration_config.PARAMETERS.check(dict(disintegration_config.DEFAULTS, **dis))
        if mode == "power_law" and name not in liq.power_law:
            raise ParameterError(
                f"liquid_mode = 'power_law': the file gives no [liquid] power_law for {name}; allowed: 'model' with z"
            )
        if mode == "model" and checked["z"] is None:
            porosity = params.load_formulation(name).porosity
            disintegration_config.z_for(name, checked["z_source"], porosity)  # no z for the blend: an error now
    except ParameterError as exc:
        raise ParameterError(f"{ff.path} [run]: {exc}") from None
    dis.update(state=str(out / "compact"), out=str(out / "disintegrate"))
    return Plan(ff.path, name, out, comp, dis, tuple(warnings), dict(ff.files), target, relation)


def _stage(script: str, p: dict, files: dict, log, rerun: bool = False) -> tuple[dict, bool]:
    """Reuse the finished run with these parameters and the same formulation file (``files``: its SHA-256), else
    run it, resuming an interrupted one; ``rerun`` replaces a finished one regardless.  (manifest, whether it ran)."""
    folder = Path(p["out"])
    man = None if rerun else finished_with(folder, {k: v for k, v in p.items() if k != "threads"})
    if man is not None and (man.get("formulation_file") or {}).get("sha256") == files:
        log(f"{folder.name}: finished run reused")
        return man, False
    resume = not rerun and (folder / "checkpoint").is_dir() and not (folder / "manifest.json").exists()
    run = dict(p, resume=True) if resume else dict(p, overwrite=True) if (folder / "manifest.json").exists() else p
    log(f"{folder.name}: {'resuming' if resume else 'running'} {script} (log: {folder / 'log.txt'})")
    res = run_script(script, run, folder.parent / f"{folder.name}.job")
    if res.returncode != 0:
        raise RuntimeError(f"{script} failed (exit {res.returncode}); see {res.stdout_path} and {folder / 'log.txt'}")
    return load_manifest(folder, required=True), True


def compact_formulation(pl: Plan, log=print) -> Path:
    """Run (or reuse) the compaction of a :class:`Plan` (searching the pressure where the file gives a target
    porosity only); the compaction run folder."""
    pl.out.mkdir(parents=True, exist_ok=True)
    for w in pl.warnings:
        log(f"WARNING: {w}")
    if pl.target_porosity is None:
        _stage("compact.py", pl.compaction, pl.files, log)
        return Path(pl.compaction["out"])
    return Path(search_pressure(pl, log)[0])


def run_formulation(pl: Plan, log=print, report: bool = True) -> dict:
    """Run (or reuse) the two stages of a :class:`Plan` and write its report; the disintegration manifest.

    A compaction that ran again (its parameters or the file changed) makes the disintegration run again too."""
    pl.out.mkdir(parents=True, exist_ok=True)
    for w in pl.warnings:
        log(f"WARNING: {w}")
    if pl.target_porosity is None:
        _, compacted = _stage("compact.py", pl.compaction, pl.files, log)
        dis = pl.disintegration
    else:
        best, compacted = search_pressure(pl, log)
        dis = dict(pl.disintegration, state=best)
    man, _ = _stage("disintegrate.py", dis, pl.files, log, rerun=compacted)
    if report:
        from analysis.report import build_report

        path = build_report([Path(dis["out"]), Path(dis["state"])], out=pl.out / "report.html")
        log(f"report: {path}")
    return man


def search_pressure(pl: Plan, log) -> tuple[str, bool]:
    """Compact at the pressures of the secant search (:func:`compaction.pressure_search.next_pressure`) until the
    porosity inside the tablet is within 0.5 points of the target; the compact closest to it, and whether any
    compaction ran.  Every try is a run folder ``compact_<MPa>MPa`` (reused when finished); ``pressure_search.csv``
    lists them.  A try that did not settle after ejection is named in the log and the table."""
    history, folders, rows, ran = [], [], [], False
    while True:
        step = next_pressure(history, pl.target_porosity, pl.relation, **SEARCH)
        if step.done:
            break
        p = dict(pl.compaction, pressure=step.pressure, out=str(pl.out / f"compact_{step.pressure / 1e6:.1f}MPa"))
        man, did = _stage("compact.py", p, pl.files, log)
        ran |= did
        r = man["results"]
        eps = float(r["porosity_in_cylinder_final"])
        settled = bool(r.get("relax_settled", True))
        history.append((step.pressure, eps))
        folders.append(p["out"])
        rows.append(
            {
                "pressure_MPa": round(step.pressure / 1e6, 2),
                "porosity_in_tablet_pct": round(100 * eps, 3),
                "settled": settled,
                "folder": p["out"],
            }
        )
        log(
            f"pressure search: {step.pressure / 1e6:.1f} MPa -> {100 * eps:.2f} % inside the tablet "
            f"(target {100 * pl.target_porosity:.2f} %)"
            + ("" if settled else "; WARNING: did not settle after ejection")
        )
    write_csv(pl.out / "pressure_search.csv", pd.DataFrame(rows))
    best = folders[step.best]
    log(
        f"pressure search {step.status}: {history[step.best][0] / 1e6:.1f} MPa, {100 * history[step.best][1]:.2f} % "
        f"against {100 * pl.target_porosity:.2f} % ({len(history)} compactions; prior: {pl.relation.source})"
    )
    return best, ran
