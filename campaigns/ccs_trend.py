"""The disintegrant-trend decomposition (issue 20, part 1): which ingredient decides whether more CCS swells
slower or faster.

The thesis finds the PH101 + 8 % CCS tablet slower to its swelling maximum than the 2 % one, about twice
(Fig. 6.10, section 6.4; section 5.3 in the experiment and its DEM); our validation runs give the
opposite (``docs/validation.md``).  This campaign swells one pair of compacts (PH101 + 2 % and + 8 % CCS,
the same scale, seed and fill rule) under configurations that differ from a base in one ingredient each,
and reports T*_max(8 %) / T*_max(2 %) for every configuration and every measure of the swelling:

``base``
    The code's defaults (quasi-static scheme, plain cap-area f_w, eps0 inside the cylinder, pore-cell
    wetted porosity, Delaunay cells of the centres, thesis Luding set, chapter-6 model front with Table
    6.4 z), stopped on the two-face thickness so that the front-face maximum, which comes first, is
    confirmed in the same run.
``power_law``, ``fw_thesis_rules``, ``box_thesis``, ``wetted_voxel``, ``holder_front``, ``holder_back``,
``calibrated``
    One switch of the base each (:data:`CONFIGS`).
``thesis_quasistatic``
    Every switch at the thesis's value except the scheme.
``small_quasistatic`` / ``small_realtime``
    The scheme switch: the thesis's configuration on a smaller, thinner tablet (:data:`SMALL_SCALE`) with the
    quasi-static scheme and with the thesis's real-time scheme (1e5-step updates, its damping and 3/(4 r)
    mass scaling).  Real time costs about 0.4 ms per DEM step at 200 spheres here, 3.5e7 steps per 35 s,
    so the pair is compared on the small tablet with both schemes, as the issue allows.

The measure (front face, two-face thickness, the signal against a sample holder) is a switch too: every
run reports each measure its time series has, with its own maximum and whether the run's stop rule
(:class:`disintegration.macro.StopRule`, the run's own hold and tolerance) confirms it.

The eighth ingredient of the issue, the regular (weighted) triangulation of PFV against SciPy's Delaunay
of the centres, is decided by ``make bench-pore-cells`` (``docs/validation.md``): on every validation
compact the mean inscribed radius differs by 2-6 % and the cell porosity by 0.2-1.8 %, and the 8 %
compacts differ from the 2 % ones by less than 3 points of that; it is not run (see the section).

The section ends with a generated conclusion (:func:`conclusion`): each ingredient's ratio against the
configuration it changes (:data:`INGREDIENTS`, :func:`effects`), which of them turn it to about 2 or into the
thesis's direction, and what is still pending.  Beside it, :func:`pore_closure`: how far the pore radius ahead of the
front (``r_c``) fell below its start in each finished model-front run and when it was back, the thesis's
mechanism measured directly.

``python -m campaigns.ccs_trend run`` runs what is missing (one job at a time by default, each resumable:
an interrupted campaign continues where it stopped), ``report`` writes ``docs/validation/ccs_trend.csv``
and the section from the finished runs, listing the pending ones.
"""

from __future__ import annotations

import math
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from disintegration.macro import MEASURE_COLUMNS, StopRule, replay_stop
from measures.curves import deepest_dip, normalised_time, swelling_maximum
from runfolder.files import PROJECT_ROOT, save_figure, write_csv
from runfolder.manifest import finished_with

from . import plans
from .plans import Record, finished, reusable, run_one
from .sections import SECTIONS, and_list, md_table
from .validation.disintegration_runs import THICKNESS_RERUNS_CSV

WORKDIR = PROJECT_ROOT / "runs" / "ccs_trend"
CSV = SECTIONS / "ccs_trend.csv"
CLOSURE_CSV = SECTIONS / "ccs_trend_pore_closure.csv"
FIGURE = SECTIONS / "ccs_trend.png"
FORMULATIONS = ("PH101_CCS2", "PH101_CCS8")
STUDY_SCALE = 0.1
"""Share of Table 5.4's counts: about 1,100-1,250 spheres, die radius 0.32 mm, the thesis's thickness (the die
area scales with the count).  On the 0.1-scale PH101 + 5 % CCS bench tablet the model-front maximum came at
20.3 s, against 20.0 s at 0.33 scale (``make bench-speed-scan``, validation table), at a third of the cost."""
SMALL_SCALE = 0.02
"""The real-time pair's tablet: the counts of 0.02 of Table 5.4 (about 220-250 spheres) in a die of
:data:`SMALL_DIE_RADIUS`, so about 0.3 mm thick (``small_*``)."""
SMALL_DIE_RADIUS = 0.25e-3
"""At 0.02 scale the default die (0.14 mm radius, 1.8 D50) makes a column 3.5 times as tall as it is wide: measured,
the PH101 + 8 % CCS one never settled after ejection (voxel porosity 0.99 at 157,000 relaxation steps) and the
2 % one read 24 % in a box of 0.5 D50 shrink.  A 0.25 mm radius, as the 150-sphere test compacts, gives a flat
tablet."""
SMALL_SHRINK_D50 = 0.5
"""Voxel-box shrink of the small tablet, per face in D50: the thesis's 2 D50 would leave too small a box; 0.5 as
the 150-sphere test compacts."""
SEED = 1

SWITCHES = {
    "scheme": ("realtime", "quasistatic"),
    "fw_thesis_rules": (True, False),
    "porosity_box": ("thesis", "in_cylinder"),
    "wetted_porosity": ("cells", "voxel"),
    "holder": ("none", "front"),
    "dem_params": ("thesis", "calibrated"),
    "liquid_mode": ("model", "power_law"),
}
"""Each ingredient: (the thesis's value, the alternative); ``triangulation`` and ``measure`` are reported too.
For the front, the thesis's chapter 6 (Fig. 6.10) uses the model; chapter 5 the power law."""

THESIS = {"scheme": "realtime", "fw_thesis_rules": True, "porosity_box": "thesis", "wetted_porosity": "cells"}

CONFIGS = {
    "base": {},
    "power_law": {"liquid_mode": "power_law"},
    "fw_thesis_rules": {"fw_thesis_rules": True},
    "holder_front": {"holder": "front", "stop_measure": "holder"},
    "box_thesis": {"porosity_box": "thesis"},
    "wetted_voxel": {"wetted_porosity": "voxel"},
    "calibrated": {"dem_params": "calibrated"},
    # moved before the thesis-scheme rows (session of 2026-12-18, order only): the measure of the flow cell and
    # the TPI, cheap, before the rows that take hours
    "holder_back": {"holder": "back", "stop_measure": "holder"},
    "thesis_quasistatic": {"fw_thesis_rules": True, "porosity_box": "thesis"},
    "small_quasistatic": {"fw_thesis_rules": True, "porosity_box": "thesis", "scale": SMALL_SCALE},
    "small_realtime": {
        "fw_thesis_rules": True,
        "porosity_box": "thesis",
        "scheme": "realtime",
        "scale": SMALL_SCALE,
    },
}
"""Configuration -> what differs from the base (in :data:`CONFIGS` order: the order they are run in).
``scale`` and ``dem_params`` pick the compact; the rest are disintegration parameters."""

RATIO_BAND = 0.10
"""|ratio - 1| within which the section calls the two tablets unordered."""
ABOUT_TWO = 1.5
"""A ratio at or above this counts as the thesis's "about 2" in the conclusion (the geometric middle of 1 and 2 is
1.41; 1.5 rounded up).  Set when the conclusion was written (session of 2026-12-18), after every quasi-static
row had finished (none above 1.13) and before the real-time pair had."""
TRANSIENT_WETTED = 0.5
"""A maximum reached with less of the tablet wetted than this is a contact transient, not the tablet's swelling
maximum (the wetted face held by the holder: its maximum at 0.1 s); the conclusion leaves such a row out."""

INGREDIENTS = (
    ("the scheme: the thesis's real time against quasi-static", "small_realtime", "small_quasistatic"),
    ("f_w: the appendix rules", "fw_thesis_rules", "base"),
    ("initial porosity: the thesis's box", "box_thesis", "base"),
    ("wetted porosity: voxels instead of Delaunay-cell solid angles", "wetted_voxel", "base"),
    ("a sample holder under the back face", "holder_back", "base"),
    ("a sample holder against the wetted face", "holder_front", "base"),
    ("compacts: the calibrated Luding set", "calibrated", "base"),
    ("the front: Table 5.6 power law instead of the chapter-6 model", "power_law", "base"),
    ("every thesis switch but the scheme", "thesis_quasistatic", "base"),
    ("the real-time pair's smaller, thinner tablet", "small_quasistatic", "thesis_quasistatic"),
)
"""(what changes, configuration, the configuration it is compared with), in the issue's order: each row of the
conclusion is that configuration's ratio against its reference's on the same measure.  The holder signal is
compared with the reference's front face, the thesis's measure."""

BASE_DISINTEGRATION = {"liquid_mode": "model", "stop_measure": "thickness", "resume": True}
"""The base's disintegration parameters beyond the code's defaults: the chapter-6 model front (Fig. 6.10; the
driver's default front is the power law) and the stop on the thickness."""
COMPACT_KEYS = ("scale", "dem_params")


def compact_name(formulation: str, scale: float, dem_params: str) -> str:
    return f"compact_{formulation}_scale{scale:g}_{dem_params}" + (
        f"_r{SMALL_DIE_RADIUS * 1e6:.0f}um_shrink{SMALL_SHRINK_D50:g}" if scale == SMALL_SCALE else ""
    )


def compaction_plan(workdir: Path = WORKDIR) -> dict:
    """Compact name -> compact.py parameters, for every compact a configuration needs."""
    plan = {}
    for cfg in CONFIGS.values():
        scale, dem = cfg.get("scale", STUDY_SCALE), cfg.get("dem_params", "thesis")
        for f in FORMULATIONS:
            name = compact_name(f, scale, dem)
            plan[name] = {
                "formulation": f,
                "scale": scale,
                "dem_params": dem,
                "seed": SEED,
                "out": str(workdir / name),
                "resume": True,
            }
            if scale == SMALL_SCALE:
                plan[name].update(voxel_box_shrink_d50=SMALL_SHRINK_D50, die_radius=SMALL_DIE_RADIUS)
    return plan


def disintegration_plan(workdir: Path = WORKDIR) -> dict:
    """Run name -> disintegrate.py parameters, configuration by configuration (the run order)."""
    plan = {}
    for cname, cfg in CONFIGS.items():
        scale, dem = cfg.get("scale", STUDY_SCALE), cfg.get("dem_params", "thesis")
        extra = {k: v for k, v in cfg.items() if k not in COMPACT_KEYS}
        for f in FORMULATIONS:
            name = f"{cname}_{f}"
            plan[name] = dict(
                BASE_DISINTEGRATION,
                **extra,
                state=str(workdir / compact_name(f, scale, dem)),
                out=str(workdir / name),
            )
    return plan


def run_all(workdir: Path = WORKDIR, only: str | None = None, jobs: int = 1, threads: int = 1) -> list[str]:
    """Run the missing compactions, then the missing disintegrations (``jobs`` at a time, in plan order);
    returns the runs still missing.  ``only``: run only names containing it."""
    comp = compaction_plan(workdir)
    runs = disintegration_plan(workdir)
    recorded = {n for n, p in runs.items() if finished(p) is None} - set(table(workdir)[1])

    def one(script, name, p):
        run_one("ccs_trend", script, name, p, workdir, threads, only, recorded)

    needed = {Path(p["state"]).name for n, p in runs.items() if (only in n if only else n not in recorded)}
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(lambda kv: one("compact.py", *kv), [kv for kv in comp.items() if kv[0] in needed]))
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(lambda kv: one("disintegrate.py", *kv), runs.items()))
    return [n for n, p in runs.items() if finished(p) is None]


# --------------------------------------------------------------------------- the table


def measure_maximum(ts: pd.DataFrame, measure: str, par: dict, res: dict) -> dict | None:
    """Maximum of one measure of a finished run's time series and whether the run's stop rule confirms it.

    Returns None when the run does not have the measure (the holder signal of a free tablet).
    ``confirmed``: :class:`~disintegration.macro.StopRule` with the run's ``stop_hold``, ``stop_rel_tol``
    and ``stop_min_hold_s`` would have stopped on this series inside the run (the maximum is followed by
    the wait the rule asks for, with the front through).
    """
    col = MEASURE_COLUMNS[measure]
    if col not in ts or not ts[col].notna().any():
        return None
    t = ts["time_s"].to_numpy(float)
    s = ts[col].fillna(0.0).to_numpy(float)
    t_max, s_max = swelling_maximum(t, s, par["stop_rel_tol"])
    front_done = ((ts["front_depth_m"] >= res["h0_m"]) | (ts["wetted_fraction"] >= 0.999)).to_numpy()
    rule = StopRule(par["stop_hold"], par["stop_rel_tol"], res["stop_min_hold_s"])
    return {
        "t_max_s": float(t_max),
        "t_star_max": float(normalised_time(t_max, res["diffusivity_for_t_star_m2_s"], res["h0_m"])),
        "confirmed": replay_stop(t, s, front_done, rule) is not None,
        "swelling_max_um": 1e6 * float(s_max),
        "wetted_at_t_max": float(np.interp(t_max, t, ts["wetted_fraction"].to_numpy(float))),
    }


def measure_maxima(run: Path, man: dict):
    """(measure, :func:`measure_maximum`) for every measure the finished run in ``run`` (manifest ``man``) has,
    the maximum's floats rounded to 5 significant decimals for the tables."""
    ts = pd.read_csv(Path(run) / "timeseries.csv")
    for measure in MEASURE_COLUMNS:
        m = measure_maximum(ts, measure, man["parameters"], man["results"])
        if m is not None:
            yield measure, {k: (round(v, 5) if isinstance(v, float) else v) for k, v in m.items()}


COLUMNS = [
    "configuration",
    "formulation",
    "measure",
    "scheme",
    "fw_thesis_rules",
    "porosity_box",
    "wetted_porosity",
    "holder",
    "dem_params",
    "liquid_mode",
    "triangulation",
    "scale",
    "t_max_s",
    "t_star_max",
    "confirmed",
    "swelling_max_um",
    "wetted_at_t_max",
    "released_fraction",
    "eps0_pct",
    "eps0_box_pct",
    "stop_reason",
    "dem_steps",
    "wall_s",
    "particles",
    "git_commit",
]


def table(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """One row per finished run and measure (:data:`COLUMNS`; a run whose folder is gone from ``record``,
    default the committed table), and the names of the runs not finished."""
    record = record or Record(CSV, ("configuration", "formulation"), measured="dem_steps")
    rows, missing = [], []
    plan = disintegration_plan(workdir)
    for cname, cfg in CONFIGS.items():
        for f in FORMULATIONS:
            name = f"{cname}_{f}"
            p = plan[name]
            run = Path(p["out"])
            man = finished_with(run, reusable(p))
            if man is None:
                kept = record.get((cname, f))
                if not kept:
                    missing.append(name)
                rows += kept
                continue
            par, res = man["parameters"], man["results"]
            for measure, m in measure_maxima(run, man):
                rows.append(
                    {
                        "configuration": cname,
                        "formulation": f,
                        "measure": measure,
                        "scheme": par["scheme"],
                        "fw_thesis_rules": bool(par["fw_thesis_rules"]),
                        "porosity_box": par["porosity_box"],
                        "wetted_porosity": par["wetted_porosity"] if par["liquid_mode"] == "model" else "-",
                        "holder": par.get("holder", "none"),
                        "dem_params": man["compaction"].get("dem_params", "thesis"),
                        "liquid_mode": par["liquid_mode"],
                        "triangulation": "delaunay" if par["liquid_mode"] == "model" else "-",
                        "scale": cfg.get("scale", STUDY_SCALE),
                        **m,
                        "released_fraction": round(res["released_fraction_final"], 4),
                        "eps0_pct": round(100 * res["eps0"], 2),
                        "eps0_box_pct": round(100 * res.get("eps0_box", math.nan), 2),
                        "stop_reason": res["stop_reason"],
                        "dem_steps": man["dem_steps"],
                        "wall_s": round(man["wall_s"], 1),
                        "particles": int(sum(res["particles"].values())),
                        "git_commit": man["git_commit"][:12],
                    }
                )
    return pd.DataFrame(rows, columns=COLUMNS), missing


CLOSURE_COLUMNS = [
    "run",
    "formulation",
    "scheme",
    "holder",
    "dem_params",
    "r_c_initial_um",
    "r_c_min_um",
    "r_c_min_change_pct",
    "ps_over_ps0_min",
    "t_r_c_min_s",
    "t_r_c_back_s",
    "t_max_s",
    "particles",
    "git_commit",
]
"""The pore-closure table: the pore radius ahead of the front (``r_c_m``) at the start, at its deepest fall and
when it was back (:func:`measures.curves.deepest_dip`), beside the time of the maximum of the run's stop
measure.  ``ps_over_ps0_min`` is the smallest pore-size ratio, the quantity of the thesis's Fig. 6.10(b) (its map of
the minimum PS/PS0 of the pores at the front, closure "more significant for c_CCS > 5 %")."""


def pore_closure(plan: dict, csv: Path = CLOSURE_CSV) -> pd.DataFrame:
    """One row per finished model-front run of ``plan`` (run name -> disintegrate.py parameters), with
    :data:`CLOSURE_COLUMNS`; a run whose folder is gone from the committed ``csv``, a run never recorded not
    at all (the table began after some run folders were gone).

    The thesis explains the 8 % CCS tablet's slowness by the closure of the pores behind and ahead of the front
    by fast-swelling CCS (section 5.3: more than 30 % smaller pores for 8 %; Table 6.4's smaller z): ``r_c``
    is the radius through which the chapter-6 model front flows, so its fall is that closure as the model sees
    it."""
    record = Record(csv, "run", measured="r_c_min_um")
    rows = []
    for name, p in plan.items():
        if p.get("liquid_mode") != "model":
            continue
        run = Path(p["out"])
        man = finished_with(run, reusable(p))
        if man is None:
            rows += record.get(name)
            continue
        par = man["parameters"]
        ts = pd.read_csv(run / "timeseries.csv")
        first, low, t_min, t_back = deepest_dip(ts["time_s"], ts["r_c_m"])
        col = MEASURE_COLUMNS[par["stop_measure"]]
        t_max, _ = swelling_maximum(
            ts["time_s"].to_numpy(float), ts[col].fillna(0.0).to_numpy(float), par["stop_rel_tol"]
        )
        rows.append(
            {
                "run": name,
                "formulation": man["compaction"]["formulation"],
                "scheme": par["scheme"],
                "holder": par.get("holder", "none"),
                "dem_params": man["compaction"].get("dem_params", "thesis"),
                "r_c_initial_um": round(1e6 * first, 3),
                "r_c_min_um": round(1e6 * low, 3),
                "r_c_min_change_pct": round(100 * (low / first - 1), 1),
                "ps_over_ps0_min": round(low / first, 3),
                "t_r_c_min_s": round(t_min, 4),
                "t_r_c_back_s": round(t_back, 4),
                "t_max_s": round(float(t_max), 3),
                "particles": int(sum(man["results"]["particles"].values())),
                "git_commit": man["git_commit"][:12],
            }
        )
    return pd.DataFrame(rows, columns=CLOSURE_COLUMNS)


def closure_pairs(df: pd.DataFrame) -> list:
    """(8 % row, 2 % row) of the pore-closure table ``df`` for every 8 % CCS run whose 2 % partner (the same run
    name with the formulation swapped) is in it."""
    rows = {r.run: r for r in df.itertuples()}
    pairs = []
    for hi in rows.values():
        if hi.formulation == FORMULATIONS[1]:
            lo = rows.get(hi.run.replace(FORMULATIONS[1], FORMULATIONS[0]))
            if lo is not None:
                pairs.append((hi, lo))
    return pairs


def closure_text(df: pd.DataFrame, csv: Path = CLOSURE_CSV, note: str = "") -> str:
    """The pore-closure table (committed as ``csv``; ``note``: what it leaves out), and for each 2 % / 8 % CCS
    pair which one's pores closed more ahead of the front, for how long against its time to the maximum."""
    if not len(df):
        return ""

    def back(r):
        if r.r_c_min_change_pct >= 0:
            return "never below its start"
        if not math.isfinite(r.t_r_c_back_s):
            return "not back at its start inside the run"
        return f"back at its start at {r.t_r_c_back_s:.3g} s ({100 * r.t_r_c_back_s / r.t_max_s:.1f} % of t_max)"

    pairs = []
    for hi, lo in closure_pairs(df):
        more = "more" if hi.r_c_min_change_pct < lo.r_c_min_change_pct else "less"
        pairs.append(
            f"- `{hi.run}` against `{lo.run}`: the 8 % tablet's pores ahead of the front close {more} "
            f"({hi.r_c_min_change_pct:+.0f} % at {hi.t_r_c_min_s:.3g} s, {back(hi)}) than the 2 % tablet's "
            f"({lo.r_c_min_change_pct:+.0f} % at {lo.t_r_c_min_s:.3g} s, {back(lo)}); t_max {hi.t_max_s:.3g} s "
            f"against {lo.t_max_s:.3g} s."
        )
    return (
        "\nPore closure ahead of the front, the thesis's explanation of the 8 % tablet's slowness (section 5.3: "
        "more than 30 % smaller pores for 8 % CCS; Fig. 6.10(b): the minimum PS/PS0, closure more significant above "
        "5 % CCS): `r_c`, the pore radius the model front flows through, at the "
        f"start, at its deepest fall and when it was back, for every finished model-front run{note} "
        f"(`docs/validation/{csv.name}`):\n\n"
        + md_table(df.drop(columns=["git_commit"]))
        + "\n\n"
        + "\n".join(pairs)
        + "\n"
    )


def ratios(df: pd.DataFrame) -> pd.DataFrame:
    """T*_max(8 % CCS) / T*_max(2 % CCS) per configuration and measure, with whether both maxima are confirmed."""
    out = []
    for (cname, measure), sub in df.groupby(["configuration", "measure"], sort=False):
        by = sub.set_index("formulation")
        if not set(FORMULATIONS) <= set(by.index):
            continue
        lo, hi = by.loc[FORMULATIONS[0]], by.loc[FORMULATIONS[1]]
        out.append(
            {
                "configuration": cname,
                "measure": measure,
                "t_star_max_2pct": lo["t_star_max"],
                "t_star_max_8pct": hi["t_star_max"],
                "ratio_8_to_2": round(hi["t_star_max"] / lo["t_star_max"], 3) if lo["t_star_max"] > 0 else math.nan,
                "both_confirmed": bool(lo["confirmed"] and hi["confirmed"]),
                "wetted_at_t_max_8pct": hi["wetted_at_t_max"],
            }
        )
    return pd.DataFrame(out)


def section(workdir: Path = WORKDIR, pore_cells_csv: Path = SECTIONS / "pore_cells_triangulation.csv") -> str:
    record = Record(CSV, ("configuration", "formulation"), measured="dem_steps")
    df, missing = table(workdir, record)
    write_csv(CSV, df)
    r = ratios(df)
    closure = pore_closure(disintegration_plan(workdir), CLOSURE_CSV)
    write_csv(CLOSURE_CSV, closure)
    parts = [
        "## The disintegrant effect: decomposition (issue 20, part 1)\n",
        "Generated by `make validate-ccs-trend` (`python -m campaigns.ccs_trend run`, then `report`): one pair of "
        f"compacts, PH101 + 2 % and + 8 % CCS at {STUDY_SCALE:g} of Table 5.4's counts (seed {SEED}, same fill "
        "rule and compaction defaults; the thesis's thickness), swollen under configurations that each change one "
        "ingredient of the base (the code's defaults, model front, stopped on the two-face thickness so that the "
        "earlier front-face maximum is confirmed in the same run). `confirmed`: the run's own stop rule, replayed on "
        "that measure's series, would have stopped inside the run. Every row of every measure in "
        "`docs/validation/ccs_trend.csv`. The thesis: T*_max(8 %) / T*_max(2 %) about 2 (Fig. 6.10, section 6.4).\n",
    ] + [t + "\n" for t in record.text("runs") if t]
    if len(r):
        parts.append("T*_max(8 %) / T*_max(2 %) by configuration and measure:\n")
        parts.append(md_table(r, {"t_star_max_2pct": ".4g", "t_star_max_8pct": ".4g", "wetted_at_t_max_8pct": ".3g"}))

        def named(sub):
            return (
                ", ".join(f"{a.configuration} / {a.measure} ({a.ratio_8_to_2:.2f})" for a in sub.itertuples()) or "none"
            )

        band = RATIO_BAND
        parts.append(
            f"\nOrder of the two tablets, with a band of +-{100 * band:.0f} % counted as no order (about three times "
            "the "
            "3.5 % a 2 % change of the DEM step moved T*_max by on a 0.1-scale CCS tablet; the band was set after the "
            "first two configurations had finished): 8 % slower, the thesis's direction: "
            + named(r[r.ratio_8_to_2 > 1 + band])
            + "; no order: "
            + named(r[(r.ratio_8_to_2 >= 1 - band) & (r.ratio_8_to_2 <= 1 + band)])
            + "; 8 % faster: "
            + named(r[r.ratio_8_to_2 < 1 - band])
            + ".\n"
        )
        parts.append(conclusion(r, missing, closure))
        if plot(r, FIGURE):
            parts.append(f"\n![CCS ratio by configuration](validation/{FIGURE.name})\n")
        shown = df[[c for c in COLUMNS if c not in ("triangulation", "git_commit")]]
        parts.append("\nEvery run and measure:\n")
        parts.append(md_table(shown))
        parts.append(
            size_text(
                size_table(
                    r,
                    SECTIONS / "disintegration.csv",
                    SECTIONS / "disintegration_calibrated.csv",
                    THICKNESS_RERUNS_CSV,
                )
            )
        )
    parts.append(_box_text(df))
    parts.append(
        closure_text(
            closure, CLOSURE_CSV, " (the table began after the 0.1-scale runs' folders were gone: theirs are not in it)"
        )
    )
    parts.append("\n" + _triangulation_text(pore_cells_csv))
    if missing:
        parts.append(
            f"\nPending ({len(missing)} of {len(df.groupby(['configuration', 'formulation'])) + len(missing)} runs "
            "not finished when this section was written; `make validate-ccs-trend` resumes them): "
            + ", ".join(f"`{m}`" for m in missing)
            + ".\n"
        )
    return "\n".join(parts)


SIZE_ROWS = {
    # configuration of this study -> (compacts' Luding set, what else differs from the code's defaults)
    "small_quasistatic": ("thesis", "every thesis switch but the scheme"),
    "thesis_quasistatic": ("thesis", "every thesis switch but the scheme"),
    "base": ("thesis", "the code's defaults"),
    "calibrated": ("calibrated", "the code's defaults"),
}


def size_table(r: pd.DataFrame, thesis_csv: Path, calibrated_csv: Path, reruns_csv: Path | None = None) -> pd.DataFrame:
    """The 8 %/2 % ratio by tablet size, from every campaign that swelled a 2 %/8 % CCS pair quasi-statically:
    this study's rows (:data:`SIZE_ROWS`, model front), the thesis-parameter validation (``thesis_csv``,
    ``docs/validation/disintegration.csv``: front face, and the thickness from its time of maximum) and the
    calibrated re-run (``calibrated_csv``, ``docs/validation/disintegration_calibrated.csv``: every measure but
    the held face), each pair of one front and one scale.  Where the thesis-parameter validation stopped a run
    before its thickness maximum and ran it again to it (``reruns_csv``,
    ``docs/validation/disintegration_thickness_reruns.csv``: same compact and front), the thickness is the rerun's.

    The campaigns differ in more than the size (their switches are named), so the table tests the tablet-size
    hypothesis only as far as no trend with ``scale`` shows across it.
    """
    out = []
    for row in r.itertuples():
        if row.configuration in SIZE_ROWS and row.wetted_at_t_max_8pct >= TRANSIENT_WETTED:
            dem, rest = SIZE_ROWS[row.configuration]
            scale = SMALL_SCALE if row.configuration.startswith("small") else STUDY_SCALE
            out.append(
                (
                    scale,
                    dem,
                    rest,
                    f"ccs_trend {row.configuration}",
                    "model",
                    row.measure,
                    row.ratio_8_to_2,
                    row.both_confirmed,
                )
            )

    def pair(df, label, dem, rest):
        """This study's :func:`ratios`, with (scale, front) as the configuration of each pair."""
        keyed = df.assign(configuration=[(float(a), f) for a, f in zip(df["scale"], df["liquid_mode"])])
        for row in ratios(keyed).itertuples():
            if row.wetted_at_t_max_8pct >= TRANSIENT_WETTED and math.isfinite(row.ratio_8_to_2):
                scale, front = row.configuration
                out.append((scale, dem, rest, label, front, row.measure, row.ratio_8_to_2, row.both_confirmed))

    if thesis_csv.exists():
        d = pd.read_csv(thesis_csv)
        d = d.assign(scale=np.where(d.particles < 5000, 0.33, 1.0))  # the reduced validation scale, or the thesis's
        front = d.assign(measure="front_face", confirmed=True)
        # the thickness's T*: its time of maximum on the run's own t -> T* factor (D / H0^2)
        thick = d.assign(
            measure="thickness",
            t_star_max=d.t_max_thickness_s * d.t_star_max / d.t_max_s,
            confirmed=d.thickness_max_confirmed.astype(bool),
            wetted_at_t_max=1.0,  # the thickness maximum comes after the front is through in these runs
        )
        rest = "the defaults of its time"
        pair(front, "validation (thesis parameters)", "thesis", rest)
        if reruns_csv is not None and Path(reruns_csv).exists():
            key = ["formulation", "liquid_mode", "particles"]
            rerun = pd.read_csv(reruns_csv).set_index(key)
            runs = thick.set_index(key).index
            hit = runs.isin(rerun.index)
            if hit.any():
                got = rerun.loc[runs[hit]]
                thick.loc[hit, "t_star_max"] = got["t_star_max_thickness"].to_numpy()
                thick.loc[hit, "confirmed"] = True  # stopped by its own rule on the thickness
                rest += "; a thickness from its thickness-stopped rerun where there is one"
        pair(thick, "validation (thesis parameters)", "thesis", rest)
    if calibrated_csv.exists():
        d = pd.read_csv(calibrated_csv)
        d = d[d.measure != "front_face"]  # the face the holder holds back: its maximum is no swelling maximum
        pair(d, "part 2 (calibrated)", "calibrated", "the code's defaults, a holder against the wetted face")
    cols = ["scale", "dem_params", "switches", "campaign", "front", "measure", "ratio_8_to_2", "both_confirmed"]
    return pd.DataFrame(out, columns=cols).sort_values(["dem_params", "scale", "campaign"], kind="stable")


def size_text(t: pd.DataFrame) -> str:
    """The tablet-size paragraph: what the ratio does with the scale, from :func:`size_table`."""
    if not len(t):
        return ""
    full = t[t.scale >= 1.0]
    trend = []
    for dem, sub in t.groupby("dem_params", sort=False):
        lo, hi = sub[sub.scale == sub.scale.min()], sub[sub.scale == sub.scale.max()]
        if sub.scale.nunique() > 1:
            trend.append(
                f"{dem} compacts: {lo.ratio_8_to_2.min():.2f}-{lo.ratio_8_to_2.max():.2f} at {lo.scale.iloc[0]:g} of "
                f"the counts, {hi.ratio_8_to_2.min():.2f}-{hi.ratio_8_to_2.max():.2f} at {hi.scale.iloc[0]:g}"
            )
    return (
        "\nThe tablet's size, from every campaign that swelled this pair quasi-statically (each "
        "campaign's other switches named; `both_confirmed` false: a lower bound or the largest value inside the "
        "run):\n\n"
        + md_table(t)
        + "\n\n"
        + (("By size: " + "; ".join(trend) + ". ") if trend else "")
        + f"Largest ratio at any measured size {t.ratio_8_to_2.max():.2f}"
        + (
            f"; at the thesis's counts {full.ratio_8_to_2.min():.2f}-{full.ratio_8_to_2.max():.2f} "
            f"({and_list(full.campaign.unique())}).\n"
            if len(full)
            else f", at most {t.scale.max():g} of Table 5.4's counts; no 2 % CCS tablet has been swollen at the "
            f"thesis's counts, so the size hypothesis is open above {t.scale.max():g}.\n"
        )
    )


def effects(r: pd.DataFrame) -> pd.DataFrame:
    """Each ingredient's ratio against its reference's (:data:`INGREDIENTS`), one row per measure both have.

    Rows whose 8 % maximum is a transient (:data:`TRANSIENT_WETTED`) are left out; ``verdict`` is
    ``"about 2"`` (ratio >= :data:`ABOUT_TWO`), ``"thesis's direction"`` (above the band, from a reference
    inside it or below), or ``"no"``.
    """
    ok = r[r.wetted_at_t_max_8pct >= TRANSIENT_WETTED].set_index(["configuration", "measure"])
    out = []
    for label, cname, ref in INGREDIENTS:
        for measure in ("front_face", "thickness", "holder"):
            if (cname, measure) not in ok.index:
                continue
            ref_measure = "front_face" if measure == "holder" else measure
            if (ref, ref_measure) not in ok.index:
                continue
            ratio, before = ok.loc[(cname, measure), "ratio_8_to_2"], ok.loc[(ref, ref_measure), "ratio_8_to_2"]
            if ratio >= ABOUT_TWO:
                verdict = "about 2"
            elif ratio > 1 + RATIO_BAND >= before:
                verdict = "thesis's direction"
            else:
                verdict = "no"
            out.append(
                {
                    "ingredient": label,
                    "configuration": cname,
                    "reference": ref,
                    "measure": measure if measure == ref_measure else f"{measure} / {ref_measure}",
                    "ratio_reference": before,
                    "ratio": ratio,
                    "change": round(ratio - before, 3),
                    "both_confirmed": bool(ok.loc[(cname, measure), "both_confirmed"]),
                    "verdict": verdict,
                }
            )
    return pd.DataFrame(out)


MARKERS = {"front_face": "o", "thickness": "s", "holder": "^"}


def plot(r: pd.DataFrame, path: Path = FIGURE) -> Path | None:
    """T*_max(8 %) / T*_max(2 %) per configuration (one marker per measure; transients left out, as in the
    conclusion) against the band of no order, the "about 2" bound and the thesis's 2."""
    ok = r[r.wetted_at_t_max_8pct >= TRANSIENT_WETTED]
    if not len(ok):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(ok.configuration))
    fig, ax = plt.subplots(figsize=(6.5, 0.35 * len(names) + 1.6))
    ax.axvspan(1 - RATIO_BAND, 1 + RATIO_BAND, color="0.9", label=f"no order (+-{100 * RATIO_BAND:.0f} %)")
    ax.axvline(ABOUT_TWO, color="0.5", ls=":", label=f'"about 2" from {ABOUT_TWO:g}')
    ax.axvline(2.0, color="k", ls="--", label="thesis, Fig. 6.10")
    for measure, marker in MARKERS.items():
        sub = ok[ok.measure == measure]
        if len(sub):
            y = [names.index(c) for c in sub.configuration]
            filled = sub.both_confirmed.to_numpy(bool)
            ax.scatter(sub.ratio_8_to_2[filled], np.array(y)[filled], marker=marker, label=measure, zorder=3)
            if (~filled).any():
                ax.scatter(
                    sub.ratio_8_to_2[~filled],
                    np.array(y)[~filled],
                    marker=marker,
                    facecolors="none",
                    edgecolors="k",
                    zorder=3,
                    label=f"{measure}, not confirmed",
                )
    ax.set_yticks(range(len(names)), names)
    ax.invert_yaxis()
    ax.set_xlim(0, max(2.3, 1.1 * float(ok.ratio_8_to_2.max())))
    ax.set_xlabel("T*_max(8 % CCS) / T*_max(2 % CCS)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    save_figure(fig, path)
    plt.close(fig)
    return path


def conclusion(r: pd.DataFrame, missing: list[str], closure: pd.DataFrame | None = None) -> str:
    """The section's conclusion, from the ratios ``r`` (:func:`ratios`), the runs still ``missing`` and the
    pore-closure table (:func:`pore_closure`)."""
    e = effects(r)
    if not len(e):
        return ""
    table_md = md_table(e.drop(columns=["configuration"]))
    pending = [lab for lab, c, ref in INGREDIENTS if any(m.startswith((f"{c}_", f"{ref}_")) for m in missing)]
    two, direction = e[e.verdict == "about 2"], e[e.verdict == "thesis's direction"]
    scheme = next(lab for lab, c, _ in INGREDIENTS if c == "small_realtime")
    ok = r[r.wetted_at_t_max_8pct >= TRANSIENT_WETTED]
    span = f"{ok.ratio_8_to_2.min():.2f} to {ok.ratio_8_to_2.max():.2f}"

    def rows(sub):
        return "; ".join(
            f"{a.ingredient}, {a.measure}: {a.ratio_reference:.2f} -> {a.ratio:.2f}" for a in sub.itertuples()
        )

    parts = [
        "\n**Conclusion** (generated from the ratios above). Each ingredient against the configuration it changes "
        f'(the 8 % ratio counts as "about 2" from {ABOUT_TWO:g}, a bound set when this conclusion was written, after '
        "every quasi-static row and before the real-time pair had finished; maxima reached with less than "
        f"{100 * TRANSIENT_WETTED:.0f} % of the tablet wetted are transients and left out):\n",
        table_md,
    ]
    if len(two):
        parts.append(f"\nThe ingredient that turns the ratio to about 2: {rows(two)}.")
    elif len(direction):
        parts.append(
            "\nNo single ingredient turns the ratio to about 2. Into the thesis's direction, short of it: "
            f"{rows(direction)}."
        )
    else:
        parts.append("\nNo single ingredient turns the ratio from below 1 to about 2, nor into the thesis's direction.")
    parts.append(
        f" Over every configuration and measure the ratio lies from {span}, against about 2 in the thesis's DEM and "
        "experiment (Fig. 6.10)."
    )
    if pending:
        parts.append(" Not measured yet (runs pending): " + "; ".join(pending) + ".")
    dyn = e[e.ingredient == scheme]
    if len(dyn):
        parts.append(
            " The thesis's dynamic explanation (pores closed by CCS swelling faster than the contacts give way, "
            "section 5.3), tested with its real-time scheme on the small pair: "
            + "; ".join(f"{a.measure} {a.ratio_reference:.2f} -> {a.ratio:.2f}" for a in dyn.itertuples())
            + (", the 8 % tablet relatively faster in real time, not slower." if (dyn.change < 0).all() else ".")
        )
    pairs = closure_pairs(closure) if closure is not None and len(closure) else []
    if pairs:
        more = sum(hi.r_c_min_change_pct < lo.r_c_min_change_pct for hi, lo in pairs)
        back = [100 * r.t_r_c_back_s / r.t_max_s for pair in pairs for r in pair if math.isfinite(r.t_r_c_back_s)]
        parts.append(
            f" The mechanism the thesis names, pores closing ahead of the front, is measured in {len(pairs)} pair(s) "
            f"(pore-closure table below): the 8 % tablet's close more in {more} of them"
            + (
                f", and every fall is over (the radius back at its start) by {max(back):.0f} % of the run's time to "
                "the maximum"
                if len(back) == 2 * len(pairs)
                else ""
            )
            + "."
        )
    if not len(two):
        parts.append(
            " What to trust: the model's ordering by porosity (validation sections); not its ordering by CCS content, "
            "which no configuration measured here separates from 1 by the thesis's factor, so the experiment's 8 %-"
            "slower result is the one to trust and the thesis's DEM agreement with it is not reproduced. "
            + (
                "The thesis attributes the 8 % tablet's slowness to pores closed by CCS swelling faster than the "
                "contacts can give way (Sweijen et al. 2020, section 5.3), a dynamic effect only the real-time scheme "
                "can show; its pair is the test of that."
                if scheme in pending
                else "Next hypotheses (not tested): the tablet's size at the thesis's counts (its DEM ran Table "
                "5.4's counts; every pair here is smaller, size table below), and the reading of the thesis's "
                "figure (Fig. 6.10 is a map interpolated between its runs, section 6.3.4, so its 'about twice' at "
                "15 % is read off the map). Not the front: "
                "both fronts are fitted to the measured penetration (Table 5.6; Table 6.4's z), which is slower for "
                "8 % CCS, and with either the 8 % tablet is not slower here (`power_law` and `base` rows)."
            )
        )
    return "\n".join(parts[:2]) + "\n" + "".join(parts[2:]) + "\n"


def _box_text(df: pd.DataFrame) -> str:
    """Whether the thesis's voxel box (``porosity_box = "thesis"``) gave these compacts another initial porosity
    than the in-cylinder one at all: at a small scale the box, shrunk by ``voxel_box_shrink_d50`` per face, can
    lie wholly inside the tablet's cylinder."""
    base = df[(df.configuration == "base") & df.eps0_box_pct.notna()].drop_duplicates("formulation")
    if not len(base):
        return ""
    same = bool((base.eps0_box_pct == base.eps0_pct).all())
    values = ", ".join(f"{r.formulation} {r.eps0_pct:.2f} % / {r.eps0_box_pct:.2f} %" for r in base.itertuples())
    return (
        f"\nThe third ingredient at this scale: initial porosity inside the cylinder / in the thesis's box: {values}. "
        + (
            "The same: the box, shrunk by 2 D50 per face, lies inside the tablet's cylinder, so `box_thesis` does not "
            "test the box's empty corners in eps0 on these compacts (at the thesis's scale it does: "
            "`docs/validation.md`, validation section). What differs from `base` comes from the wetted zone's box "
            "during the run, or from the code between the two runs' commits (`git_commit` in the CSV).\n"
            if same
            else "They differ, so `box_thesis` tests the box's corners.\n"
        )
    )


def _triangulation_text(path: Path) -> str:
    if not path.exists():
        return "Pore cells (regular against Delaunay triangulation): `make bench-pore-cells` has not been run.\n"
    d = pd.read_csv(path)
    rel = d[d.triangulation.str.startswith("regular /")]
    ccs = rel[rel.compact.str.contains("CCS2|CCS8")]
    lines = [
        "Pore cells, the eighth ingredient: the regular (weighted) triangulation PFV uses against the Delaunay "
        "triangulation of the centres (`make bench-pore-cells`, every validation compact): the mean inscribed radius "
        f"differs by {rel.pore_radius_mean_um.abs().min():.1f} to {rel.pore_radius_mean_um.abs().max():.1f} %, the "
        f"cell porosity by {rel.cell_porosity_mean.abs().min():.1f} to {rel.cell_porosity_mean.abs().max():.1f} %."
    ]
    if len(ccs):
        lines.append(
            " On the 2 % and 8 % CCS compacts: "
            + ", ".join(f"{c.compact.split('/')[-1]} {c.pore_radius_mean_um:+.1f} % radius" for c in ccs.itertuples())
            + ". The model front's rate goes as the square root of the radius (Eq. 6.3 with Carman-Kozeny), so the "
            "difference between the two compacts moves the front's 8 %-to-2 % speed ratio by about 1-2 %, too little "
            "to turn a ratio of T*_max from below 1 to about 2; the pair is not run."
        )
    return "".join(lines) + "\n"


def main(argv=None) -> int:
    return plans.main("ccs_trend", __doc__, WORKDIR, disintegration_plan, run_all, section, argv, jobs=True)


if __name__ == "__main__":
    sys.exit(main())
