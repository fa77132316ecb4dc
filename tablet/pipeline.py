"""A formulation file through compaction, disintegration and the report (``python -m tablet run``).

Stages, each a run folder under ``--out``: ``compact/`` (``yade_scripts/compact.py`` with
``formulation_file``), ``disintegrate/`` (``yade_scripts/disintegrate.py`` on it), ``report.html``.  A
finished stage with the same parameters is reused; an interrupted one is resumed (``resume = 1``).
Everything is checked before the first YADE process starts: the file
(:func:`params.load_formulation_file`), its ``[run]`` table and the options against the two drivers'
declared parameters, and the front (a power law or a z for the model, or a regression that covers the blend).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import params
from compaction import config as compaction_config
from disintegration import config as disintegration_config
from launch.process import run_script
from params import ParameterError
from runfolder.manifest import finished_with, load_manifest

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


def plan(file, out, overrides: dict | None = None) -> Plan:
    """Check a formulation file and its run settings; raises :class:`params.ParameterError` before anything runs.

    ``overrides`` (the command line's) take precedence over the file's ``[run]`` table.  The file is laid over
    the library only while it is checked (each YADE process lays it over its own).
    """
    try:
        return _plan(file, out, overrides)
    finally:
        params.clear_formulation_file()


def _plan(file, out, overrides):
    ff = params.load_formulation_file(file)
    comp, dis = split_run_settings(ff.path, {**dict(ff.run), **(overrides or {})})
    out = Path(out).resolve()
    comp = dict({"scale": DEFAULT_SCALE}, **comp, formulation_file=str(ff.path), out=str(out / "compact"))
    try:
        compaction_config.validate(dict(comp))  # the whole compaction, with the file laid over the library
    except ParameterError as exc:
        raise ParameterError(f"{ff.path} [run]: {exc}") from None
    liq = params.load_liquid()
    name = ff.formulation.name
    mode = dis.get("liquid_mode") or ("power_law" if name in liq.power_law else "model")
    dis["liquid_mode"] = mode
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
    return Plan(ff.path, name, out, comp, dis, ff.warnings, dict(ff.files))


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


def run_formulation(pl: Plan, log=print, report: bool = True) -> dict:
    """Run (or reuse) the two stages of a :class:`Plan` and write its report; the disintegration manifest.

    A compaction that ran again (its parameters or the file changed) makes the disintegration run again too."""
    pl.out.mkdir(parents=True, exist_ok=True)
    for w in pl.warnings:
        log(f"WARNING: {w}")
    _, compacted = _stage("compact.py", pl.compaction, pl.files, log)
    man, _ = _stage("disintegrate.py", pl.disintegration, pl.files, log, rerun=compacted)
    if report:
        from analysis.report import build_report

        path = build_report([Path(pl.disintegration["out"]), Path(pl.compaction["out"])], out=pl.out / "report.html")
        log(f"report: {path}")
    return man
