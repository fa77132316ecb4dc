"""The disintegration validation re-run on calibrated compacts and the experiment's measure (issue 20, part 2).

The configuration, fixed before any of its runs, and why (``docs/decisions.md``, issue 20):

compacts
    The calibrated Luding set (``make validate-compaction DEM=calibrated``): its porosity inside the tablet
    matches Table 5.8, where the thesis set's compacts are 2-4 points too dense inside the cylinder.
measure
    The sample holder against the wetted front face (``holder = "front"``) and its signal, the back face's
    displacement away from it: what the flow cell's TPI measures (section 5.2.2, "the front face swelling
    lifts the tablet off the sample holder").  The runs stop on it; the front-face and two-face thickness
    maxima of the same runs are reported beside it.
the rest
    The code's defaults, each the physically right one of its pair in part 1 (the decomposition): the
    quasi-static scheme, converged and the fastest available (its real-time partner is part 1's last row);
    the porosity inside the cylinder (the thesis's box counts the die's empty corners as pore); the
    geometric cap-area ``f_w`` rule (the appendix's rules are its code's, with their quirks); the wetted
    porosity of the chapter-6 model's own pore cells, SciPy's Delaunay of the centres (within 2-6 % of the
    regular triangulation's radii, ``make bench-pore-cells``).  No alternative in part 1 turned the CCS
    ratio towards the thesis's 2, so none is chosen, or left out, for its ratio.

Runs: every Table 5.3 formulation with the Table 5.6 power-law front and the chapter-6 model front (Table
6.4 z) on its reduced-scale calibrated compact, and PH101 15 %, PH101 + 2 % CCS and PH101 + 8 % CCS at thesis
scale with the power-law front (the experiment's own front, as the thesis-parameter thesis-scale run).  The 2 %
CCS tablet joined the thesis-scale runs after part 1's conclusion had named the tablet's size as the next
hypothesis: with it the CCS ratio is measured at the thesis's counts.  Each runs to its
confirmed holder-signal maximum or :data:`END_TIME`; a run that ends unconfirmed is continued to a later end
(:data:`EXTENDED_END_TIME`), and one still unconfirmed is listed as such.

``python -m campaigns.disintegration_calibrated run`` (``make validate-disintegration DEM=calibrated``) runs
what is missing (resumable; ``--jobs 2`` runs two at a time, the thesis-scale ones on one thread each),
``report`` writes ``docs/validation/disintegration_calibrated.csv`` and the section, beside the
thesis-parameter runs of ``docs/validation/disintegration.csv``.
"""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

import params
from runfolder.files import PROJECT_ROOT, write_csv

from . import plans
from .ccs_trend import RATIO_BAND, closure_text, measure_maxima, pore_closure
from .compaction_validation import FULL_SCALE, REDUCED_SCALE, WORKDIRS
from .plans import Record, finished, run_one
from .sections import SECTIONS, and_list, md_table
from .validation import DISINTEGRATION_COLUMNS

WORKDIR = PROJECT_ROOT / "runs" / "validation_disintegration_calibrated"
COMPACTS = WORKDIRS["calibrated"]
CSV = SECTIONS / "disintegration_calibrated.csv"
CLOSURE_CSV = SECTIONS / "disintegration_calibrated_pore_closure.csv"
CURVES_CSV = SECTIONS / "disintegration_calibrated_curves.csv"
"""Each finished run's swelling curves, resampled for the figure, so that it is drawn whole on a machine that
lacks some of the run folders."""
FIGURE = SECTIONS / "disintegration_calibrated.png"
CURVE_POINTS = 150
"""Times per recorded curve, evenly spaced from 0 to the run's end (0.15-0.9 s apart for these runs)."""
CURVE_COLUMNS = ["run", "t_s", "t_star", "holder_signal_m", "thickness_swelling_m"]
SERIES = {"porosity": ("PH101_e10", "PH101_e15", "PH101_e22"), "CCS": ("PH101_CCS2", "PH101_CCS5", "PH101_CCS8")}
THESIS_CSV = SECTIONS / "disintegration.csv"
"""The thesis-parameter validation runs (``make validate-disintegration``): front face, no holder."""
END_TIME = 120.0
"""Physical time [s] a run stops at without a confirmed maximum (the thesis's chapter-5 experiments ran 60-120 s;
the slowest thesis-parameter maximum, PH101 10 % with the model front, came at 59 s)."""
CONFIG = {"holder": "front", "stop_measure": "holder", "end_time": END_TIME, "resume": True}
"""What every run sets beyond the code's defaults (see the module docstring for why)."""
FRONTS = ("power_law", "model")
FULL_SCALE_FRONT = "power_law"
COLUMNS = DISINTEGRATION_COLUMNS + [
    "dem_params",
    "measure",
    "holder",
    "confirmed",
    "swelling_max_um",
    "wetted_at_t_max",
    "scale",
    "stop_reason",
    "git_commit",
]
"""The thesis-parameter table's columns, then dem_params, measure and holder (the issue's), then the rest."""


def run_name(formulation: str, front: str, full: bool = False) -> str:
    return f"{formulation}_{front}_" + ("full" if full else f"scale{REDUCED_SCALE}")


EXTENDED_END_TIME = {run_name("PH101_e10", "power_law"): 1.5 * END_TIME}
"""Runs that reached :data:`END_TIME` with their holder maximum not confirmed -> the later ``end_time`` [s] they
are continued to from their kept checkpoint (``extend = 1``), as the issue asks ("runs extended until it is").
The rule, set when the first such run ended (2026-12-22, after seeing only that it ended unconfirmed, its
maximum at 88.4 s needing about 1.5 x 88.4 = 133 s): half of :data:`END_TIME` more at a time until confirmed;
the stop rule still ends the run at its confirmation, so the physics does not depend on this number."""


def disintegration_plan(workdir: Path = WORKDIR, compacts: Path = COMPACTS) -> dict:
    """Run name -> disintegrate.py parameters: the reduced-scale runs first, then thesis scale."""
    plan = {}
    for f in params.load_formulations():
        for front in FRONTS:
            plan[run_name(f, front)] = {"state": str(compacts / f"{f}_scale{REDUCED_SCALE}"), "liquid_mode": front}
    for f in FULL_SCALE["calibrated"]:
        plan[run_name(f, FULL_SCALE_FRONT, True)] = {
            "state": str(compacts / f"{f}_full"),
            "liquid_mode": FULL_SCALE_FRONT,
        }
    out = {n: dict(CONFIG, **p, out=str(workdir / n)) for n, p in plan.items()}
    for n, end in EXTENDED_END_TIME.items():
        out[n] = {k: v for k, v in out[n].items() if k != "resume"} | {"end_time": end, "extend": True}
    return out


def run_all(workdir: Path = WORKDIR, only: str | None = None, jobs: int = 1, threads: int = 1) -> list[str]:
    """The missing reduced-scale runs ``jobs`` at a time, then the thesis-scale ones (the CCS pair first) ``jobs``
    at a time, or one at a time on two threads if ``jobs`` is 1; returns the runs still missing.  The compacts come
    from ``make validate-compaction DEM=calibrated``."""
    plan = disintegration_plan(workdir)
    recorded = {n for n, p in plan.items() if finished(p) is None} - set(table(workdir)[1])
    reduced = [(n, p) for n, p in plan.items() if not n.endswith("_full")]

    def one(name, p, threads):
        run_one("disintegration_calibrated", "disintegrate.py", name, p, workdir, threads, only, recorded)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(lambda kv: one(*kv, threads), reduced))
    # thesis scale: the CCS pair first (the size hypothesis); with jobs > 1 side by side on `threads` each (a second
    # thread gives 1.33x, two runs 2x), else one at a time on 2 threads
    full = sorted((kv for kv in plan.items() if kv[0].endswith("_full")), key=lambda kv: "CCS" not in kv[0])
    full_threads = threads if jobs > 1 else max(threads, 2)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(lambda kv: one(*kv, full_threads), full))
    return [n for n, p in plan.items() if finished(p) is None]


# --------------------------------------------------------------------------- tables


def table(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """One row per finished run and measure (:data:`COLUMNS` and ``run``; a run whose folder is gone from
    ``record``, default the committed table), and the runs not finished."""
    record = record or Record(CSV, "run", measured="dem_steps")
    forms = params.load_formulations()
    rows, missing = [], []
    for name, p in disintegration_plan(workdir).items():
        man = finished(p)
        if man is None:
            kept = record.get(name)
            if not kept:
                missing.append(name)
            rows += kept
            continue
        par, res = man["parameters"], man["results"]
        f = man["compaction"]["formulation"]
        for measure, m in measure_maxima(p["out"], man):
            rows.append(
                {
                    "formulation": f,
                    "c_ccs_pct": round(100 * forms[f].c_ccs, 1),
                    "eps0_pct": round(100 * res["eps0"], 2),
                    "liquid_mode": par["liquid_mode"],
                    "particles": int(sum(res["particles"].values())),
                    **m,
                    "released_fraction": round(res["released_fraction_final"], 4),
                    "dem_steps": man["dem_steps"],
                    "wall_s": round(man["wall_s"], 1),
                    "dem_params": man["compaction"].get("dem_params", "thesis"),
                    "measure": measure,
                    "holder": par.get("holder", "none"),
                    "scale": 1.0 if name.endswith("_full") else REDUCED_SCALE,
                    "stop_reason": res["stop_reason"],
                    "git_commit": man["git_commit"][:12],
                    "run": name,
                }
            )
    return pd.DataFrame(rows, columns=COLUMNS + ["run"]), missing


def curves(workdir: Path = WORKDIR, record: Record | None = None) -> pd.DataFrame:
    """The holder-signal and thickness curves of every finished run (:data:`CURVE_COLUMNS`, :data:`CURVE_POINTS`
    times each, linearly interpolated in its time series), from its folder, else from the committed
    :data:`CURVES_CSV`."""
    record = record or Record(CURVES_CSV, "run")
    parts = []
    for name, p in disintegration_plan(workdir).items():
        if finished(p) is None:
            kept = record.get(name)
            if kept:
                parts.append(pd.DataFrame(kept))
            continue
        ts = pd.read_csv(Path(p["out"]) / "timeseries.csv")
        t = ts["time_s"].to_numpy(float)
        grid = np.linspace(0.0, t[-1], CURVE_POINTS)
        cols = {c: np.interp(grid, t, ts[c].to_numpy(float)) for c in CURVE_COLUMNS[2:]}
        cols = {"t_star": cols["t_star"].round(8), **{c: v.round(10) for c, v in cols.items() if c != "t_star"}}
        parts.append(pd.DataFrame({"run": name, "t_s": grid.round(4), **cols}))  # to 0.1 ms, 1e-8, 0.1 nm
    return pd.concat(parts, ignore_index=True)[CURVE_COLUMNS] if parts else pd.DataFrame(columns=CURVE_COLUMNS)


def plot(cur: pd.DataFrame, df: pd.DataFrame, path: Path = FIGURE) -> Path | None:
    """The holder signal over its maximum against T*: the porosity and the CCS series (:data:`SERIES`), one panel
    each per front, thesis-scale runs dashed, each run's T*_max (holder) marked; ``None`` without curves."""
    if not len(cur):
        return None
    from analysis.figures import swelling_panels

    t_max = df[df["measure"] == "holder"].set_index("run")["t_star_max"]
    panels, dashed, marks, colours = {}, set(), {}, {}
    for front in FRONTS:
        for series, forms in SERIES.items():
            title = f"{series} series, {front.replace('_', ' ')} front"
            panels[title], marks[title] = {}, {}
            for i, f in enumerate(forms):
                for full in (False, True):
                    name = run_name(f, front, full)
                    label = f + (", thesis scale" if full else "")
                    colours[label] = f"C{i}"  # a formulation's colour in every panel
                    if (cur["run"] == name).any():
                        panels[title][label] = cur[cur["run"] == name]
                        marks[title][label] = float(t_max.get(name, np.nan))
                        if full:
                            dashed.add(label)
    return swelling_panels(panels, path, column="holder_signal_m", dashed=dashed, marks=marks, colours=colours)


def thesis_parameter_rows(path: Path = THESIS_CSV) -> pd.DataFrame:
    """The thesis-parameter validation runs as rows of this table's shape (front face, no holder)."""
    if not path.exists():
        return pd.DataFrame(columns=COLUMNS)
    df = pd.read_csv(path)
    df = df.assign(
        dem_params="thesis",
        measure="front_face",
        holder="none",
        scale=np.where(df["particles"] > 8000, 1.0, REDUCED_SCALE),
    )
    return df


def trends(df: pd.DataFrame, dem_params: str, measure: str, full: bool = False) -> list[str]:
    """The thesis's two trends on one set's reduced-scale (``full``: thesis-scale) runs and one measure, per front:
    the porosity ordering T*_max(10 %) > T*_max(15 %) > T*_max(22 %) and T*_max(8 % CCS) / T*_max(2 % CCS)
    (thesis: about 2)."""
    out = []
    sub = df[(df["dem_params"] == dem_params) & (df["measure"] == measure) & ((df["scale"] >= 1) == full)]
    for front in FRONTS:
        by = sub[sub["liquid_mode"] == front].set_index("formulation")
        label = f"`{dem_params}`, {measure}, {front}" + (", thesis scale" if full else "")
        held = measure == "front_face" and "holder" in by and (by["holder"] == "front").any()
        if held:
            # the holder rests against the wetted face and holds it back: that face's first peak (contact with the
            # holder) is not a swelling maximum, so its ratio is no trend (CCS2: 2.8 um at 0.23 s, 2026-12-18)
            label += " (the face the holder holds back: its maximum is not a swelling maximum, so no trend)"
        conf = by["confirmed"] if "confirmed" in by else pd.Series(True, index=by.index)

        def show(name):
            star = "" if bool(conf.get(name, True)) else "*"
            return f"{name}{star} {by.loc[name, 't_star_max']:.4g}"

        por = [f for f in ("PH101_e10", "PH101_e15", "PH101_e22") if f in by.index]
        if len(por) == 3:
            v = [float(by.loc[f, "t_star_max"]) for f in por]
            verdict = "holds" if v[0] > v[1] > v[2] else "does NOT hold"
            if held:  # the values, no verdict
                out.append(f"- {label}: T*_max " + ", ".join(show(f) for f in por) + ".")
            else:
                out.append(f"- {label}: T*_max " + " > ".join(show(f) for f in por) + f" expected: {verdict}.")
        if {"PH101_CCS2", "PH101_CCS8"} <= set(by.index):
            r = float(by.loc["PH101_CCS8", "t_star_max"]) / float(by.loc["PH101_CCS2", "t_star_max"])
            out.append(
                f"- {label}: T*_max(CCS 8 %) / T*_max(CCS 2 %) = {r:.2f} ({show('PH101_CCS8')}, "
                f"{show('PH101_CCS2')}" + (")." if held else "; thesis: about 2).")
            )
    return out


def ccs_order_lines(df: pd.DataFrame, measure: str = "holder") -> list[str]:
    """T*_max of the CCS series (:data:`SERIES`) in order of CCS content, per front at the reduced scale, each step
    as the ratio to the one before, a ratio within the decomposition's band (``ccs_trend.RATIO_BAND``) counted as
    no order; and whether T*_max rises beyond the band at every step (the thesis compares 8 % with 2 % only, so
    this is the order, not a verdict against the thesis).  Only fronts with all three runs."""
    out = []
    sub = df[(df["measure"] == measure) & (df["scale"] < 1)]
    forms = SERIES["CCS"]
    for front in FRONTS:
        by = sub[sub["liquid_mode"] == front].set_index("formulation")
        if not set(forms) <= set(by.index):
            continue
        v = [float(by.loc[f, "t_star_max"]) for f in forms]
        steps = [b / a for a, b in zip(v, v[1:])]
        kind = ["longer" if r > 1 + RATIO_BAND else "shorter" if r < 1 - RATIO_BAND else "no order" for r in steps]
        shown = [f"{forms[0]}{_star(by.loc[forms[0]])} {v[0]:.4g}"] + [
            f"{f}{_star(by.loc[f])} {t:.4g} ({r:.2f}x: {k})" for f, t, r, k in zip(forms[1:], v[1:], steps, kind)
        ]
        rises = all(k == "longer" for k in kind)
        out.append(
            f"- {measure}, {front}: T*_max "
            + ", ".join(shown)
            + (": rises with every step of CCS" if rises else ": does not rise with every step of CCS")
            + f" (a step within +-{100 * RATIO_BAND:.0f} % counts as no order)."
        )
    return out


def _star(row) -> str:
    """``*`` after a maximum not confirmed inside its run."""
    return "" if bool(row.get("confirmed", True)) else "*"


def size_lines(df: pd.DataFrame) -> list[str]:
    """T*_max at thesis scale over T*_max at the reduced scale, per formulation, front and measure that has both
    (holder signal and thickness): the size effect that part 1 named as the next hypothesis, measured directly."""
    out = []
    for measure in ("holder", "thickness"):
        sub = df[df["measure"] == measure]
        full = sub[sub["scale"] >= 1]
        for _, f in full.iterrows():
            red = sub[(sub["scale"] < 1) & (sub["formulation"] == f["formulation"])]
            red = red[red["liquid_mode"] == f["liquid_mode"]]
            if len(red):
                r = red.iloc[0]
                out.append(
                    f"- {f['formulation']}, {measure}, {f['liquid_mode']}: T*_max at thesis scale "
                    f"{f['t_star_max']:.4g}{_star(f)} over {r['t_star_max']:.4g}{_star(r)} at {r['scale']:g} of the "
                    f"counts = {f['t_star_max'] / r['t_star_max']:.2f}."
                )
    return out


def unconfirmed_text(df: pd.DataFrame) -> list[str]:
    """The maxima not confirmed inside their run, each with why: a run stops when its holder-signal maximum is
    confirmed (or at its end), so another measure that peaked later is not waited for."""
    items = []
    holder_t = df[df["measure"] == "holder"].set_index("run")["t_max_s"]
    for _, r in df[~df["confirmed"].astype(bool)].sort_values(["run", "measure"]).iterrows():
        if r["measure"] == "holder" or r["run"] not in holder_t:
            why = f"the run ended without it: {r['stop_reason']}"
        elif r["t_max_s"] > holder_t[r["run"]]:
            why = (
                f"at {r['t_max_s']:.4g} s, after the holder signal's {holder_t[r['run']]:.4g} s, "
                "whose confirmation ended the run"
            )
        else:
            why = f"the run ended at the holder signal's confirmation ({r['stop_reason']}) before this measure's"
        items.append(f"{r['run']} ({r['measure']}: {why})")
    if not items:
        return []
    return ["Maxima not confirmed inside their run: " + "; ".join(items) + ".", ""]


def section(workdir: Path = WORKDIR) -> str:
    record = Record(CSV, "run", measured="dem_steps")
    df, missing = table(workdir, record)
    write_csv(CSV, df)
    lines = [
        "## Disintegration on calibrated compacts, measured as the flow cell does (issue 20, part 2)",
        "",
        "Generated by `make validate-disintegration DEM=calibrated` (`python -m campaigns.disintegration_calibrated "
        "run`, then `report`): every Table 5.3 formulation with both fronts on its calibrated compact at "
        f"{REDUCED_SCALE:g} of Table 5.4's counts, and {and_list(FULL_SCALE['calibrated'])} at thesis scale with "
        "the power-law front (the 2 % CCS tablet added after part 1 named the tablet's size as the next "
        "hypothesis); a rigid sample holder against the wetted front face, the runs stopped on its signal "
        "(the back face's displacement, what the TPI sees); every other switch the code's default. Why this "
        "configuration, fixed before the runs: `campaigns/disintegration_calibrated.py` and `docs/decisions.md`. "
        "`confirmed`: the run's stop rule, replayed on that measure, would have stopped inside the run (`*` below: "
        f"not confirmed inside the run, which stops on the holder signal or at {END_TIME:g} s; the largest value "
        "inside it). A run that reached the end unconfirmed is continued from its kept checkpoint to a later end ("
        + ", ".join(f"{n} to {t:g} s" for n, t in EXTENDED_END_TIME.items())
        + "; the rule is in the campaign's `EXTENDED_END_TIME`). Table: "
        "`docs/validation/disintegration_calibrated.csv`; the thesis-parameter runs (front face, no holder) are "
        "`docs/validation/disintegration.csv`.",
        "",
    ]
    lines += record.text("runs")
    if len(df):
        show = df[df["measure"] == "holder"].drop(columns=["git_commit", "run", "holder", "dem_params"])
        lines += ["Holder signal (the experiment's measure):", "", md_table(show), ""]
        lines += ["The thesis's trends (reduced scale), against the thesis-parameter runs:", ""]
        thesis = thesis_parameter_rows()
        lines += trends(df, "calibrated", "holder") + trends(df, "calibrated", "front_face")
        lines += trends(df, "calibrated", "thickness") + trends(thesis, "thesis", "front_face") + [""]
        order = ccs_order_lines(df)
        if order:
            lines += ["The CCS series in order of content (reduced scale, calibrated, holder signal):", "", *order, ""]
        at_full = [t for m in ("holder", "thickness") for t in trends(df, "calibrated", m, full=True)]
        at_full += size_lines(df)
        if at_full:
            lines += ["At thesis scale:", "", *at_full, ""]
        lines += unconfirmed_text(df)
        cur = curves(workdir)
        write_csv(CURVES_CSV, cur)
        if plot(cur, df):
            drawn = set(cur["run"])
            absent = [r for r in dict.fromkeys(df["run"]) if r not in drawn]
            lines += [
                f"![holder signal against T*](validation/{FIGURE.name})",
                "",
                "The holder signal over its maximum against T* (dot: T*_max; dashed: thesis scale; curves in "
                f"`docs/validation/{CURVES_CSV.name}`)"
                + (
                    f"; no series recorded for {and_list(absent)} (finished before the curves were kept)"
                    if absent
                    else ""
                )
                + ".",
                "",
            ]
    else:
        lines += ["No run has finished yet.", ""]
    closure = pore_closure(disintegration_plan(workdir), CLOSURE_CSV)
    if len(closure):
        write_csv(CLOSURE_CSV, closure)
        lines += [closure_text(closure, CLOSURE_CSV)]
    if missing:
        lines += [
            "Pending (not finished when this section was written; the same command resumes them): "
            + ", ".join(missing)
            + ".",
            "",
        ]
    return "\n".join(lines)


def main(argv=None) -> int:
    return plans.main(
        "disintegration_calibrated", __doc__, WORKDIR, disintegration_plan, run_all, section, argv, jobs=True
    )


if __name__ == "__main__":
    sys.exit(main())
