"""Fit the Luding parameters to the porosity inside the tablet at several (formulation, pressure) points at once.

Usage::

    python -m campaigns.calibrate porosity [--targets table5.8 | targets.csv] \\
        [--space "k1=8e3:4e4:log,phi_f=0.25:0.999,kp_over_k1=14"] [--levels 3] [--iterations 6] \\
        [--scale 0.1] [--reference-scale 0.33 --reference-iterations 2] [--jobs 2] --out runs/calibration_porosity

Targets are ``formulation, pressure_MPa, porosity_pct`` rows (default: every Table 5.3 formulation at
its Table 5.3 pressure, sum convention, against Table 5.8's experimental porosity).  Each parameter
set is a compaction of every target (``yade_scripts/compact.py``, started through the loopback
launcher, ``--jobs`` at a time), measured as the porosity inside the cylindrical tablet
(``porosity_in_cylinder_final``: the thesis's voxel box without its corners outside the tablet).

Search (:mod:`compaction.luding_fit`): a full-factorial grid of ``--levels`` per searched freedom,
then up to ``--iterations`` response-surface refinements (a quadratic surface per point, the summed
squared misfit minimised on them, the proposal simulated), stopping early when a proposal repeats a
simulated set.  The search runs on small tablets (``--scale``); with ``--reference-scale`` the best
set is then run at that scale, the per-point difference between the scales is added to the
surfaces, and the search continues from there (``--reference-iterations`` times): the small
tablets find the shape of the response, the reference tablets its level.

Every run folder is kept and reused, so an interrupted calibration resumes where it stopped.
Writes in ``--out``: ``evaluations.csv`` (one row per set x point), ``sets.csv`` (one row per set
and scale: the parameters and the objective), ``calibration.json`` (the best set, its per-point
misfits, the best few sets), ``surface.png``, ``luding_calibrated.toml`` (the best set as a
``params/dem.toml`` section with its provenance) and ``log.txt`` (progress and ETA).
A set whose tablet did not settle after ejection within ``--relax-max-steps`` is reported and
excluded from the fit and from the choice of the best set.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

import params
from compaction.luding_fit import ResponseSurface, full_factorial, local_weights, parse_space, porosity_misfit, propose
from launch.process import interrupt_on_signals, run_script
from runfolder.files import PROJECT_ROOT, save_figure, write_csv, write_json, write_text
from runfolder.lock import RunFolderBusy, owned
from runfolder.manifest import finished_with, git_commit
from runfolder.progress import ProgressLog

FREEDOMS = ("k1", "kp_over_k1", "phi_f", "kc_over_k1")
"""What can be searched or fixed: Luding k1 [N/m], kp / k1 [-], PhiF [-], kc / k1 [-] (compaction.config overrides)."""
DEFAULT_SPACE = "k1=8e3:4e4:log,phi_f=0.25:0.999,kp_over_k1=14"


def load_targets(spec: str, only: list[str] | None = None) -> pd.DataFrame:
    """Target points: ``formulation``, ``pressure_Pa``, ``porosity`` (fraction inside the tablet).

    ``spec`` is ``"table5.8"`` (Table 5.3's formulations and pressures against Table 5.8's porosity)
    or a CSV with ``formulation``, ``pressure_MPa`` (or ``pressure_Pa``) and ``porosity_pct`` (or
    ``porosity``) columns.
    """
    forms = params.load_formulations()
    if spec == "table5.8":
        df = pd.DataFrame(
            [
                {"formulation": n, "pressure_Pa": f.pressure, "porosity": f.experimental_porosity}
                for n, f in forms.items()
            ]
        )
    else:
        try:
            df = pd.read_csv(spec)
        except (OSError, pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise SystemExit(f"error: --targets {spec}: cannot read it as CSV ({type(exc).__name__})")
        if "pressure_Pa" not in df and "pressure_MPa" in df:
            df["pressure_Pa"] = df["pressure_MPa"] * 1e6
        if "porosity" not in df and "porosity_pct" in df:
            df["porosity"] = df["porosity_pct"] / 100.0
        for col in ("formulation", "pressure_Pa", "porosity"):
            if col not in df:
                raise SystemExit(
                    f"error: --targets {spec}: needs a column {col!r} (or pressure_MPa / porosity_pct); has "
                    f"{list(df.columns)}"
                )
        bad = sorted(set(df.formulation) - set(forms))
        if bad:
            raise SystemExit(f"error: --targets {spec}: formulation {bad[0]!r} unknown; allowed: {sorted(forms)}")
        for col, lo, hi in (("pressure_Pa", 0.0, 2e9), ("porosity", 0.0, 1.0)):
            v = pd.to_numeric(df[col], errors="coerce")
            if not (v.notna().all() and (v > lo).all() and (v < hi).all()):
                raise SystemExit(
                    f"error: --targets {spec}: {col} must be numbers in ({lo:g}, {hi:g}); got {list(df[col])}"
                )
        df = df[["formulation", "pressure_Pa", "porosity"]].astype({"pressure_Pa": float, "porosity": float})
    if only:
        df = df[df.formulation.isin(only)]
        if df.empty:
            raise SystemExit(f"error: --only {only}: no target left")
    return df.reset_index(drop=True)


def compaction_parameters(values: dict) -> dict:
    """A parameter set (freedom -> value) as ``compact.py`` overrides (``kp`` from ``kp_over_k1``)."""
    unknown = sorted(set(values) - set(FREEDOMS))
    if unknown:
        raise ValueError(f"unknown freedom {unknown[0]!r}; allowed: {list(FREEDOMS)}")
    out = {}
    k1 = values.get("k1", params.load_dem().luding.k1)
    if "k1" in values:
        out["k1"] = float(k1)
    if "kp_over_k1" in values:
        out["kp"] = float(values["kp_over_k1"] * k1)
    for name in ("phi_f", "kc_over_k1"):
        if name in values:
            out[name] = float(values[name])
    return out


def set_id(values: dict) -> str:
    """Folder name of a parameter set: its rounded values and a short hash of the exact ones."""
    text = json.dumps({k: float(values[k]) for k in sorted(values)}, sort_keys=True)
    short = "_".join(f"{k}-{values[k]:.4g}" for k in sorted(values))
    return f"{short}_{hashlib.sha1(text.encode()).hexdigest()[:6]}"


class Calibration:
    """State of one calibration folder: its evaluations (reloaded on resume) and how to run more."""

    def __init__(self, args):
        self.args = args
        self.out = Path(args.out).resolve()
        self.out.mkdir(parents=True, exist_ok=True)
        self.targets = load_targets(args.targets, args.only)
        self.dims, self.fixed = parse_space(args.space)
        for name in [d.name for d in self.dims] + list(self.fixed):
            if name not in FREEDOMS:
                raise SystemExit(f"error: --space: unknown freedom {name!r}; allowed: {list(FREEDOMS)}")
        self.log = ProgressLog(self.out / "log.txt")
        self.rows = []
        path = self.out / "evaluations.csv"
        if path.exists():
            self.rows = pd.read_csv(path).to_dict("records")
        self.seen = (
            set()
        )  # run folders this process has evaluated: a resumed calibration replays its decisions on them only
        self.planned = 0
        self.done = 0
        self.t0 = time.time()

    # ---------------------------------------------------------------- running
    def values(self, u) -> dict:
        v = {d.name: float(d.from_unit(x)) for d, x in zip(self.dims, np.atleast_1d(u))}
        return {**v, **self.fixed}

    def _job(self, values: dict, scale: float, target) -> tuple[str, dict]:
        name = set_id(values)
        p = {
            "formulation": target.formulation,
            "pressure": float(target.pressure_Pa),
            "scale": float(scale),
            "seed": int(self.args.seed),
            "relax_max_steps": int(self.args.relax_max_steps),
            "curve_voxel_resolution": 0,
            **self.args.base,
            **compaction_parameters(values),
        }
        run = self.out / "runs" / f"scale{scale:g}" / name / target.formulation
        return str(run), p

    def check(self, values_list: list[dict]) -> None:
        """Validate every run of these sets (compaction.config) before anything is simulated."""
        from compaction.config import validate
        from params import ParameterError

        for values in values_list:
            for t in self.targets.itertuples():
                run, p = self._job(values, self.args.scale, t)
                try:
                    validate(dict(p, out=run), source=f"calibration set {set_id(values)}, {t.formulation}")
                except ParameterError as exc:
                    raise SystemExit(f"error: {exc}") from None

    def evaluate(self, values_list: list[dict], scale: float, stage: str) -> None:
        """Compact every target for every set (finished folders are reused) and record the rows."""
        jobs = []
        for values in values_list:
            for t in self.targets.itertuples():
                run, p = self._job(values, scale, t)
                jobs.append((values, t, run, p, finished_with(run, p) is not None))
        # progress counts the compactions this process runs (finished folders are reused at no cost)
        self.planned += sum(not reused for *_, reused in jobs)

        def one(job):
            values, t, run, p, reused = job
            man = Path(run) / "manifest.json"
            if not reused:
                res = run_script("compact.py", dict(p, out=run, overwrite=1), Path(run + ".job"))
                if res.returncode != 0 or not man.exists():
                    return job, None, f"exit {res.returncode}; log {res.stdout_path}"
            return job, json.loads(man.read_text()), None

        with ThreadPoolExecutor(max_workers=self.args.jobs) as pool:
            for job, man, err in pool.map(one, jobs):
                values, t, run, p, reused = job
                self.done += 0 if reused else 1
                self.rows = [r for r in self.rows if r["run"] != run]
                self.rows.append(self._row(values, scale, stage, t, run, man, err))
                self.seen.add(run)
                frac = None if reused else self.done / max(self.planned, 1)
                self.log(
                    f"{stage}: {set_id(values)} {t.formulation} at scale {scale:g}: "
                    + (
                        f"failed ({err})"
                        if err
                        else f"{self.rows[-1]['in_cylinder_porosity_pct']:.2f} % (target {100 * t.porosity:.1f} %)"
                    )
                    + (" (reused)" if reused else f" [{self.done} of {self.planned} compactions planned so far]"),
                    frac,
                )
                write_csv(self.out / "evaluations.csv", pd.DataFrame(self.rows))

    def _row(self, values, scale, stage, t, run, man, err) -> dict:
        row = {"set_id": set_id(values), "stage": stage, "scale": scale, **{f"p_{k}": v for k, v in values.items()}}
        row.update(
            formulation=t.formulation,
            pressure_MPa=t.pressure_Pa / 1e6,
            experimental_porosity_pct=100 * t.porosity,
            run=run,
        )
        if man is None:
            return {**row, "in_cylinder_porosity_pct": math.nan, "settled": False, "error": err}
        r = man["results"]
        eps = r.get("porosity_in_cylinder_final", math.nan)
        return {
            **row,
            "in_cylinder_porosity_pct": 100 * eps,
            "diff_pp": 100 * (eps - t.porosity),
            "thesis_box_porosity_pct": 100 * r["porosity_voxel_final"],
            "sphere_volume_porosity_pct": 100 * r["porosity_cylinder_final"],
            "mean_overlap_over_radius": r.get("mean_overlap_over_radius_final"),
            "mean_overlap_over_radius_peak": r.get("mean_overlap_over_radius_peak"),
            "settled": bool(r.get("relax_settled")),
            "particles": int(sum(r["particles"].values())),
            "dem_steps": man["dem_steps"],
            "wall_s": round(man["wall_s"], 1),
            "git_commit": man["git_commit"][:12],
            "error": "",
        }

    # ---------------------------------------------------------------- analysis
    def table(self, scale: float) -> pd.DataFrame:
        """Per set at ``scale``: parameters, the porosity per target (fraction) and whether all settled."""
        df = pd.DataFrame([r for r in self.rows if r["run"] in self.seen])
        if df.empty:
            return df
        df = df[np.isclose(df.scale, scale)]
        pcols = [f"p_{k}" for k in [d.name for d in self.dims] + list(self.fixed)]
        out = []
        for sid, g in df.groupby("set_id", sort=False):
            g = g.set_index("formulation").reindex(self.targets.formulation)
            if g.in_cylinder_porosity_pct.isna().any():
                continue  # an unfinished set
            row = {"set_id": sid, **{c: float(g[c].iloc[0]) for c in pcols}}
            row["settled"] = bool(g.settled.astype(bool).all())
            row["eps"] = g.in_cylinder_porosity_pct.to_numpy(float) / 100.0
            out.append(row)
        return pd.DataFrame(out)

    def unit(self, table: pd.DataFrame) -> np.ndarray:
        return np.column_stack([d.to_unit(table[f"p_{d.name}"].to_numpy(float)) for d in self.dims])

    def surfaces(self, table: pd.DataFrame, offset=None) -> list[ResponseSurface]:
        """One surface per point, fitted locally around the best settled set (:func:`local_weights`)."""
        ok = table[table.settled]
        u = self.unit(ok)
        eps = np.vstack(ok.eps.to_numpy())
        best = self.best(table, offset)
        w = local_weights(u, self.unit(best.to_frame().T)[0], self.args.bandwidth)
        return [ResponseSurface.fit(u, eps[:, i], weights=w) for i in range(len(self.targets))]

    def best(self, table: pd.DataFrame, offset=None):
        ok = table[table.settled]
        if ok.empty:
            return None
        scores = [porosity_misfit(e, self.targets.porosity, offset)["sse_pp2"] for e in ok.eps]
        return ok.iloc[int(np.argmin(scores))]


def run(args) -> dict:
    cal = Calibration(args)
    targets = cal.targets.porosity.to_numpy(float)
    dims = cal.dims
    cal.log(
        f"porosity calibration: {len(cal.targets)} points ({', '.join(cal.targets.formulation)}), searching "
        + ", ".join(f"{d.name} in [{d.lo:g}, {d.hi:g}]{' (log)' if d.log else ''}" for d in dims)
        + (f"; fixed {cal.fixed}" if cal.fixed else "")
        + f"; grid {args.levels}^{len(dims)}, up to {args.iterations} refinements at scale {args.scale:g}"
        + (f", then {args.reference_iterations} at scale {args.reference_scale:g}" if args.reference_scale else "")
    )
    grid = full_factorial(dims, args.levels)
    cal.check([cal.values(u) for u in grid])
    cal.planned = 0
    cal.evaluate([cal.values(u) for u in grid], args.scale, "grid")
    # refinement on the search scale
    for it in range(args.iterations):
        tab = cal.table(args.scale)
        u_new, pred = propose(cal.surfaces(tab), targets, cal.unit(tab), seed=it)
        if u_new is None:
            cal.log(
                f"refinement {it + 1}: the surfaces' minimum (predicted {pred:.2f} pp^2) is a simulated set: converged"
            )
            break
        cal.log(f"refinement {it + 1}: proposing {cal.values(u_new)} (predicted objective {pred:.2f} pp^2)")
        cal.evaluate([cal.values(u_new)], args.scale, f"refine{it + 1}")
    offset = None
    if args.reference_scale:
        for it in range(args.reference_iterations + 1):
            tab = cal.table(args.scale)
            cand = cal.best(tab, offset)
            values = {d.name: float(cand[f"p_{d.name}"]) for d in dims} | cal.fixed
            cal.evaluate([values], args.reference_scale, f"reference{it}")
            ref = cal.table(args.reference_scale)
            ref_row = ref[ref.set_id == cand.set_id].iloc[0]
            offset = ref_row.eps - cand.eps
            cal.log(
                f"reference {it}: {cand.set_id}: scale difference per point {np.round(100 * offset, 2).tolist()} pp; "
                f"misfit at scale {args.reference_scale:g}: "
                f"{porosity_misfit(ref_row.eps, targets)['rms_pp']:.2f} pp rms"
            )
            if it == args.reference_iterations:
                break
            u_new, pred = propose(cal.surfaces(tab, offset), targets, cal.unit(tab), offset=offset, seed=100 + it)
            if u_new is None:
                cal.log("reference: the offset surfaces' minimum is a simulated set: converged")
                break
            cal.evaluate([cal.values(u_new)], args.scale, f"reference{it}_search")
    return report(cal, offset)


def report(cal: Calibration, offset=None) -> dict:
    """Write sets.csv, calibration.json, surface.png and luding_calibrated.toml; returns the result."""
    args = cal.args
    targets = cal.targets.porosity.to_numpy(float)
    sets = []
    for scale in sorted({float(r["scale"]) for r in cal.rows}):
        tab = cal.table(scale)
        pcols = [c for c in tab.columns if c.startswith("p_")]
        for row in tab.itertuples():
            m = porosity_misfit(row.eps, targets)
            sets.append(
                {
                    "set_id": row.set_id,
                    "scale": scale,
                    **{c: getattr(row, c) for c in pcols},
                    "settled": row.settled,
                    "sse_pp2": m["sse_pp2"],
                    "rms_pp": m["rms_pp"],
                    "max_abs_pp": m["max_abs_pp"],
                    **{f"diff_pp_{f}": d for f, d in zip(cal.targets.formulation, m["diff_pp"])},
                }
            )
    sets = pd.DataFrame(sets)
    write_csv(cal.out / "sets.csv", sets)
    final_scale = args.reference_scale or args.scale
    pool = sets[(np.isclose(sets.scale, final_scale)) & sets.settled].sort_values("sse_pp2")
    if pool.empty:
        raise SystemExit(f"error: no settled parameter set at scale {final_scale:g}; see {cal.out / 'evaluations.csv'}")
    best = pool.iloc[0]
    values = {d: float(best[f"p_{d}"]) for d in [x.name for x in cal.dims] + list(cal.fixed)}
    result = {
        "objective": "sum over the points of (simulated - experimental porosity inside the tablet)^2 [pp^2]",
        "targets": cal.targets.assign(
            pressure_MPa=cal.targets.pressure_Pa / 1e6, porosity_pct=100 * cal.targets.porosity
        )[["formulation", "pressure_MPa", "porosity_pct"]].to_dict("records"),
        "space": args.space,
        "scale": args.scale,
        "reference_scale": args.reference_scale,
        "seed": args.seed,
        "best": {
            "set_id": best.set_id,
            "scale": final_scale,
            "values": values,
            "compaction_parameters": compaction_parameters(values),
            "sse_pp2": best.sse_pp2,
            "rms_pp": best.rms_pp,
            "max_abs_pp": best.max_abs_pp,
            "diff_pp": {f: best[f"diff_pp_{f}"] for f in cal.targets.formulation},
        },
        "best_few": pool.head(5).to_dict("records"),
        "scale_offset_pp": None
        if offset is None
        else dict(zip(cal.targets.formulation, np.round(100 * np.asarray(offset), 3).tolist())),
        "unsettled_sets": sorted(set(sets.set_id[~sets.settled.astype(bool)])),
        "runs": len(cal.rows),
        "git_commit": git_commit(),
    }
    write_json(cal.out / "calibration.json", result)
    write_text(cal.out / "luding_calibrated.toml", params_snippet(result, cal.out))
    plot(cal, sets, cal.out / "surface.png")
    cal.log(
        f"best set {best.set_id} at scale {final_scale:g}: rms {best.rms_pp:.2f} pp, max {best.max_abs_pp:.2f} pp; "
        f"values {values}",
        1.0,
    )
    return result


def params_snippet(result: dict, out: Path) -> str:
    """The best set as ``[luding_calibrated.<material>]`` tables of ``params/dem.toml`` (one set for every material)."""
    thesis = params.load_dem().luding
    v = result["best"]["values"]
    k1 = v.get("k1", thesis.k1)
    src = (
        f"campaigns.calibrate porosity, {out.name}, set {result['best']['set_id']} (objective: summed squared "
        f"in-tablet porosity misfit over {', '.join(t['formulation'] for t in result['targets'])}; "
        "Table 5.3 pressures, Table 5.8 porosities)"
    )
    vals = {
        "k1": (k1, "N/m"),
        "kp": (v.get("kp_over_k1", thesis.kp / thesis.k1) * k1, "N/m"),
        "kc_over_k1": (v.get("kc_over_k1", thesis.kc_over_k1), "1"),
        "ks_over_k1": (thesis.ks_over_k1, "1"),
        "phi_f": (v.get("phi_f", thesis.phi_f), "1"),
        "g0": (thesis.g0, "N s/m"),
    }
    forms = params.load_formulations()
    mats = []
    for t in result["targets"]:
        for m in forms[t["formulation"]].components:
            if m not in mats:
                mats.append(m)
    lines = [f"# written by {src}", "# one set for every material of the targets (the fit has no per-material freedom)"]
    for mat in mats:
        lines.append(f"[luding_calibrated.{mat}]")
        for key, (val, unit) in vals.items():
            fitted = key in ("k1", "kp") and ("k1" in v or "kp_over_k1" in v) or key in v
            lines.append(
                f'{key} = {{ value = {val:.6g}, unit = "{unit}", source = '
                f'"{src if fitted else "thesis value kept (Table 5.5 / Appendix A.2)"}" }}'
            )
        lines.append("")
    return "\n".join(lines)


def plot(cal: Calibration, sets: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
    d = cal.dims
    search = sets[np.isclose(sets.scale, cal.args.scale)]
    x = search[f"p_{d[0].name}"]
    y = search[f"p_{d[1].name}"] if len(d) > 1 else search.rms_pp
    sc = a.scatter(x, y, c=np.where(search.settled, search.rms_pp, np.nan), cmap="viridis_r", s=60, edgecolors="k")
    a.scatter(
        x[~search.settled.astype(bool)],
        y[~search.settled.astype(bool)],
        marker="x",
        c="r",
        s=60,
        label="did not settle",
    )
    for xi, yi, r in zip(x, y, search.rms_pp):
        a.annotate(f"{r:.1f}", (xi, yi), fontsize=7, xytext=(4, 4), textcoords="offset points")
    if d[0].log:
        a.set_xscale("log")
    a.set_xlabel(d[0].name)
    a.set_ylabel(d[1].name if len(d) > 1 else "rms misfit [pp]")
    a.set_title(f"rms porosity misfit [pp] per set (scale {cal.args.scale:g})")
    fig.colorbar(sc, ax=a)
    if (~search.settled.astype(bool)).any():
        a.legend(fontsize=7)
    top = sets[sets.settled.astype(bool)].sort_values(["scale", "sse_pp2"]).groupby("scale").head(3)
    forms = list(cal.targets.formulation)
    w = 0.8 / max(len(top), 1)
    for i, row in enumerate(top.itertuples()):
        b.bar(
            np.arange(len(forms)) + i * w,
            [getattr(row, f"diff_pp_{f}") for f in forms],
            w,
            label=f"{row.set_id[:40]} (scale {row.scale:g}, rms {row.rms_pp:.2f})",
        )
    b.axhline(0, color="k", lw=0.8)
    b.set_xticks(np.arange(len(forms)) + 0.4 - w / 2, forms, rotation=20, fontsize=8)
    b.set_ylabel("simulated - experimental porosity [pp]")
    b.set_title("per-point misfit of the best sets")
    b.legend(fontsize=6)
    save_figure(fig, path)
    plt.close(fig)


def _json_object(text: str) -> dict:
    try:
        v = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON: {exc}") from None
    if not isinstance(v, dict):
        raise argparse.ArgumentTypeError("expected a JSON object of compact.py parameters")
    owned = sorted(set(v) & {"formulation", "pressure", "out", *FREEDOMS, "kp"})
    if owned:
        raise argparse.ArgumentTypeError(f"{owned[0]!r} is set by the calibration for every run")
    return v


def parse(argv=None):
    ap = argparse.ArgumentParser(prog="python -m campaigns.calibrate porosity", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--targets", default="table5.8", help="'table5.8' or a CSV of formulation, pressure_MPa, porosity_pct"
    )
    ap.add_argument("--only", type=lambda s: s.split(","), default=None, help="comma-separated formulations to keep")
    ap.add_argument(
        "--space",
        default=DEFAULT_SPACE,
        help=f"freedoms: name=lo:hi[:log] searched, name=value fixed; names {list(FREEDOMS)}",
    )
    ap.add_argument("--levels", type=int, default=3, help="grid levels per searched freedom")
    ap.add_argument("--iterations", type=int, default=6, help="response-surface refinements at --scale")
    ap.add_argument("--scale", type=float, default=0.1, help="share of the thesis particle counts in the search")
    ap.add_argument(
        "--reference-scale",
        type=float,
        default=None,
        help="scale at which the best set is checked and the offset measured",
    )
    ap.add_argument("--reference-iterations", type=int, default=2)
    ap.add_argument(
        "--bandwidth",
        type=float,
        default=0.35,
        help="width (scaled parameters, box = 1) of the local fit around the best set",
    )
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--relax-max-steps",
        type=int,
        default=40000,
        help="a tablet not settled after ejection by then counts as not settled",
    )
    ap.add_argument("--jobs", type=int, default=2, help="compactions at a time")
    ap.add_argument(
        "--base",
        type=_json_object,
        default={},
        help='other compact.py parameters for every run, as JSON (e.g. \'{"n_particles": {"PH101": 200}, '
        '"die_radius": 2.5e-4}\')',
    )
    ap.add_argument("--out", type=Path, default=PROJECT_ROOT / "runs" / "calibration_porosity")
    a = ap.parse_args(argv)
    for name, lo, hi in (
        ("levels", 2, 9),
        ("iterations", 0, 50),
        ("reference_iterations", 0, 20),
        ("jobs", 1, 64),
        ("relax_max_steps", 1000, 10**8),
    ):
        v = getattr(a, name)
        if not lo <= v <= hi:
            ap.error(f"--{name.replace('_', '-')} = {v}: allowed {lo}-{hi}")
    for name in ("scale", "reference_scale"):
        v = getattr(a, name)
        if v is not None and not 0 < v <= 1:
            ap.error(f"--{name.replace('_', '-')} = {v}: allowed (0, 1]")
    try:
        parse_space(a.space)
    except ValueError as exc:
        ap.error(f"--space: {exc}")
    return a


def run_owned(calibration, args):
    """``calibration(args)`` while holding the calibration folder ``args.out`` (one calibration process per
    folder); ``(result, 0)``, or ``(None, 2)`` after one error line if another live calibration holds it."""
    Path(args.out).mkdir(parents=True, exist_ok=True)
    try:
        with owned(args.out, "calibration"):
            return calibration(args), 0
    except RunFolderBusy as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None, 2


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    res, code = run_owned(run, parse(argv))
    if code:
        return code
    print(json.dumps(res["best"], indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
