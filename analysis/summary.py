"""Key numbers of a disintegration run, the row a formulator (or the vDoE, Fig. 6.10) compares.

:func:`run_summary` reads a run folder (``docs/run_format.md``) and returns a
flat, JSON-serialisable dict:

========================== =====================================================================
key                        meaning
========================== =====================================================================
``name``                   run folder name
``formulation``            from the manifest (parameters or compaction entry), else ``None``
``eps0``                   initial porosity [-]: manifest ``results.eps0``, else the first finite
                           ``porosity_voxel_tablet``, else the compaction run's ``porosity_voxel_final``
``h0_m``                   initial thickness [m] (manifest, else first ``tablet_height_m``)
``t_max_s``                time of maximum front-face swelling [s] (:func:`measures.curves.swelling_maximum`,
                           the run's ``stop_rel_tol``)
``t_star_max``             ``T*`` at that time (Eq. 5.14, the ``t_star`` column)
``swelling_max_m``         maximum swelling [m]
``time_to_50pct_released_s`` first time the released fraction reaches 0.5, linearly interpolated
                           between updates [s]; ``None`` if it never does
``released_fraction_final`` last released fraction [-]
``released_fraction_at_<t>s`` released fraction at each requested time (interpolated; ``None`` past the run)
``disintegration_time_s``  first time the largest fragment holds less than ``disintegrated_below`` (10 %) of the
                           dry mass (break-up, ``disintegration.bonds``), interpolated [s]; ``None`` if never
``time_to_50pct_carried_away_s`` first time half the dry mass has been carried away [s]; ``None`` if never
``largest_fragment_mass_fraction_final`` the largest fragment's share of the dry mass at the end [-]
``carried_away_fraction_final`` dry mass carried away by the end [-] (``detach = "fragments"``)
``fragments_carried_away`` how many fragments were carried away
``min_ps_ratio``           minimum over the snapshots of PS/PS0 of the pores up to 0.2 mm behind the
                           front (Fig. 5.12b, Fig. 6.10b) [-]; ``None`` without triangulation cells
``min_ps_ratio_time_s``    when that minimum occurred [s]
``t_end_s``                last update [s]
``stop_reason``            manifest ``results.stop_reason``
========================== =====================================================================

Cheap: no voxels, no PoreSpy (the PS/PS0 curve needs only the cells).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from measures.curves import MAX_REL_TOL, swelling_maximum
from measures.fragments import first_time_below
from runfolder import runs

KEY_NUMBERS = {
    "eps0": ("initial porosity", "-"),
    "t_star_max": ("T*_max (normalised time of maximum swelling, Eq. 5.14)", "-"),
    "t_max_s": ("time of maximum swelling", "s"),
    "time_to_50pct_released_s": ("time to 50 % released", "s"),
    "disintegration_time_s": ("disintegration time (largest fragment below 10 % of the mass)", "s"),
    "largest_fragment_mass_fraction_final": ("largest fragment at the end (share of the mass)", "-"),
    "min_ps_ratio": ("minimum PS/PS0 behind the front (0.2 mm band)", "-"),
    "released_fraction_final": ("released fraction at the end", "-"),
    "swelling_max_m": ("maximum swelling", "m"),
    "h0_m": ("initial thickness", "m"),
}


def crossing_time(t, y, level) -> float | None:
    """First time ``y`` reaches ``level``, linearly interpolated between samples (``None`` if never).

    Parameters
    ----------
    t : array_like
        Increasing times [s].
    y : array_like
        Values at those times (NaNs are ignored).
    level : float

    Returns
    -------
    float or None
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    hit = np.flatnonzero(y >= level)
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0 or y[k] == y[k - 1]:
        return float(t[k])
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


def _finite_or_none(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _first_finite(values):
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v[0]) if v.size else None


def run_summary(run, released_at_s=(), ps_ratio=True, options=None) -> dict:
    """Key numbers of a disintegration run folder (see the module docstring for the keys).

    Parameters
    ----------
    run : path-like
        Disintegration run folder.
    released_at_s : sequence of float
        Times at which to report the released fraction [s].
    ps_ratio : bool
        Compute the minimum PS/PS0 behind the front from the snapshots' cells.
    options : analysis.run_analysis.AnalysisOptions, optional
        Filters and band width for PS/PS0.

    Returns
    -------
    dict
    """
    from .run_analysis import AnalysisOptions, ps_ratio_depth

    run = Path(run)
    man = runs.load_manifest(run)
    res = man.get("results") or {}
    par = man.get("parameters") or {}
    comp = man.get("compaction") if isinstance(man.get("compaction"), dict) else {}
    ts = runs.load_timeseries(run)
    t = ts["time_s"].to_numpy(float)
    s = ts["swelling_m"].to_numpy(float)

    eps0 = res.get("eps0")
    if eps0 is None and "porosity_voxel_tablet" in ts:
        eps0 = _first_finite(ts["porosity_voxel_tablet"])
    if eps0 is None:
        cdir = runs.compaction_folder(run)
        if cdir is not None:
            eps0 = (runs.load_manifest(cdir).get("results") or {}).get("porosity_voxel_final")
    h0 = res.get("h0_m") or (_first_finite(ts["tablet_height_m"]) if "tablet_height_m" in ts else None)

    t_max, s_max = swelling_maximum(t, s, par.get("stop_rel_tol", MAX_REL_TOL))
    t_star_max = None
    if np.isfinite(t_max) and "t_star" in ts:
        t_star_max = float(np.interp(t_max, t, ts["t_star"].to_numpy(float)))
    rel = ts["released_fraction"].to_numpy(float) if "released_fraction" in ts else np.full(len(t), np.nan)

    def column(name):
        return ts[name].to_numpy(float) if name in ts else np.full(len(t), np.nan)

    largest, away = column("largest_fragment_mass_fraction"), column("carried_away_fraction")
    below = float(par.get("disintegrated_below", 0.1))
    out = {
        "name": run.name,
        "formulation": par.get("formulation") or comp.get("formulation"),
        "eps0": _finite_or_none(eps0),
        "h0_m": _finite_or_none(h0),
        "t_max_s": _finite_or_none(t_max),
        "t_star_max": _finite_or_none(t_star_max),
        "swelling_max_m": _finite_or_none(s_max),
        "time_to_50pct_released_s": crossing_time(t, rel, 0.5),
        "released_fraction_final": _first_finite(rel[::-1]),
        # break-up: the crossing of the largest fragment's mass share down through disintegrated_below
        "disintegration_time_s": _finite_or_none(first_time_below(t, largest, below)),
        "time_to_50pct_carried_away_s": crossing_time(t, away, 0.5) if np.isfinite(away).any() else None,
        "largest_fragment_mass_fraction_final": _first_finite(largest[::-1]),
        "carried_away_fraction_final": _first_finite(away[::-1]),
        "fragments_carried_away": int(ts["fragments_carried_away"].iloc[-1])
        if "fragments_carried_away" in ts and len(ts)
        else None,
        "t_end_s": _finite_or_none(t[-1] if len(t) else None),
        "stop_reason": res.get("stop_reason"),
        "min_ps_ratio": None,
        "min_ps_ratio_time_s": None,
    }
    ok = np.isfinite(rel)
    for tq in released_at_s:
        v = float(np.interp(tq, t[ok], rel[ok])) if ok.any() and t[ok][0] <= tq <= t[ok][-1] else None
        out[f"released_fraction_at_{tq:g}s"] = v
    if ps_ratio:
        curve = ps_ratio_depth(runs.snapshot_index(run), options or AnalysisOptions())
        r = curve["ps_ratio"].to_numpy(float) if len(curve) else np.zeros(0)
        if np.isfinite(r).any():
            k = int(np.nanargmin(r))
            out["min_ps_ratio"] = float(r[k])
            out["min_ps_ratio_time_s"] = float(curve["time_s"].iloc[k])
    return out
