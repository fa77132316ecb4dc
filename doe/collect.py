"""One tidy table of all points of a sweep: ``results.csv`` (units in the column names).

Columns (one row per point, failed and unfinished points included with their status):

- inputs: ``point``, ``status``, ``eps0_target_pct``, ``c_ccs_pct``, ``scheme``, ``seed``,
  ``formulation``, ``particles``, ``z``, ``z_method``, ``pressure_prior_MPa``;
- compaction: ``pressure_MPa`` (accepted attempt), ``compactions`` (attempts run),
  ``pressure_search`` (converged | max_compactions | stalled), ``eps0_pct`` (the targeted
  porosity measure of the accepted tablet), ``eps0_error_pct`` (``eps0_pct - eps0_target_pct``),
  ``porosity_voxel_pct``, ``tablet_height_mm``, ``tablet_radius_mm``;
- disintegration (``manifest.json`` results, ``docs/run_format.md``): ``eps0_run_pct``,
  ``h0_mm``, ``t_max_s`` (time to maximum swelling), ``t_star_max``, ``swelling_max_um``,
  ``released_fraction_final``, ``time_to_50pct_released_s``, ``disintegration_time_s``,
  ``time_to_50pct_carried_away_s``, ``largest_fragment_mass_fraction_final`` (break-up), ``stop_reason``,
  ``released_fraction_at_<t>s`` for the spec's ``released_times_s``;
- pores: ``min_ps_over_ps0`` (minimum pore size ratio PS/PS0 of the pores up to 0.2 mm behind
  the front, Figure 6.10b) and ``min_ps_time_s`` from :func:`analysis.summary.run_summary`,
  with ``ps_source`` saying where it came from;
- bookkeeping: ``wall_s`` (whole point), ``run_dir``, ``log``, ``error``.

``failures.csv`` lists the failed points with the job, return code and log path.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from runfolder.files import write_csv
from runfolder.manifest import finished_manifest

from .points import load_points
from .state import read_status

NAN = float("nan")
PS_KEYS = ("min_ps_ratio",)  # analysis.summary.run_summary key of the minimum PS/PS0 behind the front


def _json(path) -> dict | list | None:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _released_at(run_dir: Path, times) -> dict:
    out = {f"released_fraction_at_{t:g}s": NAN for t in times}
    if not times:
        return out
    try:
        import pandas as pd

        ts = pd.read_csv(run_dir / "timeseries.csv")
    except (OSError, ValueError):
        return out
    if not {"time_s", "released_fraction"} <= set(ts.columns) or ts.empty:
        return out
    t = ts.time_s.to_numpy(float)
    f = ts.released_fraction.to_numpy(float)
    for tt in times:
        if t[0] <= tt <= t[-1]:
            out[f"released_fraction_at_{tt:g}s"] = float(np.interp(tt, t, f))
    return out


def run_numbers(run_dir: Path, times=()) -> dict:
    """``analysis.summary.run_summary`` of a disintegration run (``{}`` if unavailable or broken).

    Gives ``min_ps_ratio`` (minimum PS/PS0 of the pores up to 0.2 mm behind the front, from
    the snapshots' cells) and ``released_fraction_at_<t>s``.
    """
    try:
        from analysis.summary import run_summary  # the analysis package (issue 5)
    except ImportError:
        return {}
    try:
        return dict(run_summary(run_dir, released_at_s=tuple(times)))
    except Exception as exc:  # noqa: BLE001 - a broken summary must not break the table
        return {"_error": f"analysis.summary.run_summary failed: {type(exc).__name__}: {exc}"[:300]}


def pore_size_ratio(summary: dict, run_dir: Path) -> tuple[float, str]:
    """Minimum PS/PS0 behind the front and where it came from.

    From ``run_summary``'s ``min_ps_ratio``; without it (no triangulation cells, or the
    analysis package missing) ``min(mean_pore_radius_m) / mean_pore_radius_m[0]`` of
    ``timeseries.csv`` is reported instead and labelled as a fallback (it is over the whole
    tablet, not behind the front).
    """
    for k in PS_KEYS:
        if summary.get(k) is not None:
            return float(summary[k]), f"analysis.summary.{k}"
    try:
        import pandas as pd

        ts = pd.read_csv(run_dir / "timeseries.csv")
        r = ts.mean_pore_radius_m.to_numpy(float)
        r = r[np.isfinite(r)]
        if r.size >= 1 and r[0] > 0:
            return float(r.min() / r[0]), "timeseries mean_pore_radius_m (fallback: whole tablet)"
    except (OSError, ValueError, AttributeError, KeyError):
        pass
    return NAN, summary.get("_error", "unavailable")


def point_row(out: Path, point, released_times=()) -> dict:
    """The results row of one point (see the module docstring)."""
    from . import pressure as pr

    d = out / "points" / point.id
    st = read_status(d)
    f = point.factors
    info = point.info
    row = {
        "point": point.id,
        "status": st.get("state", "queued"),
        "eps0_target_pct": 100 * f["eps0"],
        "c_ccs_pct": 100 * f["c_ccs"],
        # the general factors (doe.spec): the disintegrant, its share, the whole blend
        **(
            {
                "disintegrant": f["disintegrant"],
                "disintegrant_pct": 100 * f["c_dis"],
                "components": "; ".join(f"{m} {100 * v:g} %" for m, v in info["components"].items()),
            }
            if "c_dis" in f
            else {}
        ),
        "scheme": f.get("scheme", (point.jobs[1].params.get("scheme", "") if len(point.jobs) > 1 else "")),
        "seed": f.get("seed", point.jobs[0].params.get("seed")),
        "formulation": info["formulation"],
        "particles": int(sum(info["particles"].values())),
        "z": info["z"],
        "z_method": info["z_method"],
        "pressure_prior_MPa": info["pressure_prior_Pa"] / 1e6,
    }
    search = _json(d / "pressure_search.json") or {}
    attempts = [a for a in search.get("compaction", []) if "attempt" in a]
    decision = next((a for a in search.get("compaction", []) if "status" in a), {})
    row["compactions"] = len(attempts) if attempts else len(list(d.glob("compaction_*/manifest.json")))
    row["pressure_search"] = decision.get("status", "")
    comp_dir = d / decision["accepted"] if decision.get("accepted") else None
    man = finished_manifest(comp_dir) if comp_dir else None
    measure = point.jobs[0].search.get("measure", "voxel") if point.jobs[0].search else "voxel"
    if man:
        r = man["results"]
        row["pressure_MPa"] = man["parameters"]["pressure"] / 1e6
        row["eps0_pct"] = 100 * pr.porosity_of(man, measure)
        row["eps0_error_pct"] = row["eps0_pct"] - row["eps0_target_pct"]
        row["porosity_voxel_pct"] = 100 * r["porosity_voxel_final"]
        row["tablet_height_mm"] = 1e3 * r["tablet_height_m"]
        row["tablet_radius_mm"] = 1e3 * r["tablet_radius_m"]
    else:
        for k in (
            "pressure_MPa",
            "eps0_pct",
            "eps0_error_pct",
            "porosity_voxel_pct",
            "tablet_height_mm",
            "tablet_radius_mm",
        ):
            row[k] = NAN
    dis_dir = d / "disintegration"
    dman = finished_manifest(dis_dir) if len(point.jobs) > 1 else None
    keys = {
        "eps0": ("eps0_run_pct", 100),
        "h0_m": ("h0_mm", 1e3),
        "t_max_s": ("t_max_s", 1),
        "t_star_max": ("t_star_max", 1),
        "swelling_max_m": ("swelling_max_um", 1e6),
        "released_fraction_final": ("released_fraction_final", 1),
        "time_to_50pct_released_s": ("time_to_50pct_released_s", 1),
        # break-up (wet-bond model): NaN for runs before it or where it did not happen
        "disintegration_time_s": ("disintegration_time_s", 1),
        "time_to_50pct_carried_away_s": ("time_to_50pct_carried_away_s", 1),
        "largest_fragment_mass_fraction_final": ("largest_fragment_mass_fraction_final", 1),
    }
    res = dman["results"] if dman else {}
    for src, (col, fac) in keys.items():
        v = res.get(src)
        row[col] = fac * float(v) if isinstance(v, (int, float)) and v is not None else NAN
    row["stop_reason"] = res.get("stop_reason", "")
    if not row["scheme"] and dman:
        row["scheme"] = (dman.get("parameters") or {}).get("scheme", "")
    summary = run_numbers(dis_dir, released_times) if dman else {}
    released = (
        _released_at(dis_dir, released_times) if dman else {f"released_fraction_at_{t:g}s": NAN for t in released_times}
    )
    for k in released:
        if summary.get(k) is not None:
            released[k] = float(summary[k])
    row.update(released)
    if dman:
        row["min_ps_over_ps0"], row["ps_source"] = pore_size_ratio(summary, dis_dir)
        row["min_ps_time_s"] = (
            summary.get("min_ps_ratio_time_s") if summary.get("min_ps_ratio_time_s") is not None else NAN
        )
    else:
        row["min_ps_over_ps0"], row["ps_source"], row["min_ps_time_s"] = NAN, "", NAN
    row["wall_s"] = st.get("wall_s", NAN)
    row["run_dir"] = str(dis_dir if dman else (comp_dir or d))
    row["log"] = st.get("log", "")
    row["error"] = st.get("error", "")
    return row


def collect(out, spec=None):
    """Write ``results.csv`` and ``failures.csv`` of the sweep folder ``out``; returns the results path.

    Parameters
    ----------
    out : path
        Sweep folder (with ``sweep.json``).
    spec : DoESpec, optional
        For the released-fraction times; read from ``out/spec.toml`` when omitted.
    """
    import pandas as pd

    out = Path(out)
    if spec is None:
        spec = _spec_of(out)
    times = tuple(spec.released_times) if spec is not None else ()
    rows = [point_row(out, p, times) for p in load_points(out)]
    df = pd.DataFrame(rows)
    path = write_csv(out / "results.csv", df)
    fails = []
    for p in load_points(out):
        st = read_status(out / "points" / p.id)
        if st.get("state") == "failed":
            fails.append(
                {
                    "point": p.id,
                    "job": st.get("folder", st.get("job")),
                    "returncode": st.get("returncode"),
                    "error": st.get("error"),
                    "log": st.get("log"),
                }
            )
    write_csv(out / "failures.csv", pd.DataFrame(fails, columns=["point", "job", "returncode", "error", "log"]))
    return path


def _spec_of(out: Path):
    from .spec import load_spec

    try:
        return load_spec(out / "spec.toml")
    except Exception:  # noqa: BLE001 - e.g. a prior path that moved: the table does not need it
        return None
