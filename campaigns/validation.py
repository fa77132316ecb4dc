"""Validation against the thesis's tables, written to ``docs/validation.md``.

Each part of the pipeline writes its own section (``docs/validation/<name>.md``
plus CSVs with the numbers); :func:`assemble` concatenates the sections into
``docs/validation.md``.  Only measured (computed) numbers go in, with the
command that produced them.

``python -m campaigns.validation foundation`` computes the pure-model checks:
the closed-form swelling capacity against Table 4.2 and the ``z`` regressions
against Tables 6.4 and 6.5.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import liquid
import params
import swelling
from launch.process import interrupt_on_signals
from measures.curves import normalised_time
from measures.voxels import porosity_inside_cylinder, voxel_box_corner_fraction
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import finished_with, load_manifest

from .sections import SECTIONS, assemble, md_table, write_section


def swelling_capacity_table() -> pd.DataFrame:
    """Closed-form ``delta r_max`` at ``r0 = D50/2`` next to Table 4.2 for the eight materials."""
    rho_w = params.water_density()
    rows = []
    for name, m in params.load_materials().items():
        dr = swelling.max_radius(m.r50, m.q_max, m.true_density, rho_w) - m.r50
        # particle radius for which the closed form gives Table 4.2's value (delta r_max is linear in r0)
        r0_match = m.delta_r_max / (dr / m.r50)
        rows.append(
            {
                "material": name,
                "q_max": m.q_max,
                "q_max_source": m.sources["q_max"],
                "r0_um": m.r50 * 1e6,
                "delta_r_max_closed_form_um": dr * 1e6,
                "delta_r_max_table_4_2_um": m.delta_r_max * 1e6,
                "ratio": dr / m.delta_r_max,
                "r0_matching_table_um": r0_match * 1e6,
            }
        )
    return pd.DataFrame(rows)


def z_tables() -> tuple[pd.DataFrame, pd.DataFrame]:
    """The section-6.3.1 regressions against Table 6.4, and the exponent method against Table 6.5."""
    lp = params.load_liquid()
    reg = lp.z_regression
    forms = params.load_formulations()
    rows = []
    for name, zc in lp.z_calibrated.items():
        f = forms[name]
        if f.c_ccs == 0:
            z_reg, which = liquid.z_ph101(f.porosity, reg.ph101_prefactor, reg.ph101_exponent), "1.2293 eps^2.5896"
        else:
            z_reg, which = liquid.z_ccs(f.c_ccs, reg.ccs_intercept, reg.ccs_slope), "0.0097 - 0.0781 c_CCS"
        rows.append(
            {
                "formulation": name,
                "z_table_6_4": zc.z,
                "regression": which,
                "z_regression": float(z_reg),
                "rel_diff_pct": 100 * (float(z_reg) / zc.z - 1),
            }
        )
    t64 = pd.DataFrame(rows)
    z15 = {round(forms[n].c_ccs, 2): lp.z_calibrated[n].z for n in lp.z_calibrated if forms[n].c_ccs > 0}
    rows = []
    for row in lp.z_exponent_method.values():
        z_ref = z15[round(row.c_ccs, 2)]
        b = liquid.exponent_for(z_ref, reg.ph101_prefactor, reg.reference_porosity)
        z = float(liquid.z_exponent_method(row.eps0, z_ref, reg.ph101_prefactor, reg.reference_porosity))
        z_from_printed_b = reg.ph101_prefactor * row.eps0**row.b
        rows.append(
            {
                "c_ccs_pct": 100 * row.c_ccs,
                "eps0_pct": 100 * row.eps0,
                "b_table_6_5": row.b,
                "b_from_table_6_4_z": b,
                "z_table_6_5": row.z,
                "z_from_our_b": z,
                "z_from_printed_b": z_from_printed_b,
                "rel_diff_printed_b_pct": 100 * (z_from_printed_b / row.z - 1),
            }
        )
    return t64, pd.DataFrame(rows)


def foundation_section() -> str:
    cap = swelling_capacity_table()
    t64, t65 = z_tables()
    write_csv(SECTIONS / "swelling_capacity.csv", cap)
    write_csv(SECTIONS / "z_regressions.csv", t64)
    write_csv(SECTIONS / "z_exponent_method.csv", t65)
    cap_md = cap.drop(columns=["q_max_source"])
    pure = t64[t64.regression.str.startswith("1.2293")]
    eps = [params.load_formulation(n).porosity for n in pure.formulation]
    slope, intercept = np.polyfit(np.log(eps), np.log(pure.z_table_6_4.to_numpy()), 1)
    logfit = (float(np.exp(intercept)), float(slope))
    cap_fmt = {
        "q_max": ".2f",
        "r0_um": ".1f",
        "delta_r_max_closed_form_um": ".2f",
        "delta_r_max_table_4_2_um": ".1f",
        "ratio": ".3f",
        "r0_matching_table_um": ".1f",
    }
    t65_fmt = {
        "c_ccs_pct": ".0f",
        "eps0_pct": ".0f",
        "b_table_6_5": ".4f",
        "b_from_table_6_4_z": ".4f",
        "z_table_6_5": ".5f",
        "z_from_our_b": ".5f",
        "z_from_printed_b": ".5f",
        "rel_diff_printed_b_pct": ".3f",
    }
    return f"""## Single-particle model and liquid-model regressions

Generated by `make validate` (`python -m campaigns.validation foundation`); numbers in
`docs/validation/swelling_capacity.csv`, `z_regressions.csv`, `z_exponent_method.csv`.

### Swelling capacity: closed form of Eq. 4.4 against Table 4.2

`r_max = r0 (1 + (Q_max - 1) rho_s / rho_w)^(1/3)` at `r0 = D50/2` (Table 4.1), `rho_w = 1000 kg/m^3`.

{md_table(cap_md, cap_fmt)}

Only CCS reproduces Table 4.2 to its printed digit (16.0 um). Table 4.2's `delta_r_max` is the
swelling measured on the six filmed particles, not the closed form at `D50/2`: the capacity is
linear in `r0`, so it depends on the size of the particles filmed (last column: the radius at which
the closed form gives the tabulated value), and for the MCC grades `Q_max` is a bulk measurement
(Table 4.1) rather than a fit to the same videos. The large, near-spherical MCC spheres come within
7 %; PH101, PH102, SSG and L-HPC do not, and would need filmed particles of the radii in the last
column (which the thesis does not report, so this cannot be checked further).

### z regressions (section 6.3.1) against Table 6.4

{md_table(t64, {"z_table_6_4": ".5f", "z_regression": ".5f", "rel_diff_pct": ".1f"})}

The PH101 power law passes within 9 % of the 15 % and 22 % points but gives 64 % more than the
calibrated z at 10 %: the printed fit is dominated by the larger z values (a least-squares fit in
log space through the same three points gives `z = {logfit[0]:.2f} eps^{logfit[1]:.3f}`). Users who
need z at 10 % porosity should prefer Table 6.4.

### Exponent method against Table 6.5

{md_table(t65, t65_fmt)}

With the printed exponents, `1.2293 eps^b` reproduces every z of Table 6.5 to within 0.2 %
(its rounding). Solving `1.2293 * 0.15^b = z(15 %)` from Table 6.4 reproduces the printed `b` for
2 % and 8 % CCS within the rounding of the 3-digit z; for 5 % CCS the printed `b = 2.8773` implies
`z(15 %) = 0.005236`, while Table 6.4 prints 0.00522 - the thesis's two tables disagree beyond
rounding for that row (tested in `tests/test_regressions.py`).
"""


# --------------------------------------------------------------------------- compaction

COMPACTION_REDUCED_SCALE = 0.33  # of the thesis particle counts: 3,100-4,000 particles, die radius 0.57 mm


def compaction_runs(workdir: Path, jobs: int = 2, reuse_only: bool = False) -> tuple[pd.DataFrame, list]:
    """Run (or reuse, when a finished run with the same parameters exists) the validation compactions.

    With ``reuse_only`` nothing new is run: finished runs are reported and the missing ones listed.
    Returns the table and the names of the missing runs.
    """
    from concurrent.futures import ThreadPoolExecutor

    from launch.process import run_script

    plan = {
        f"{name}_scale{COMPACTION_REDUCED_SCALE}": {"formulation": name, "scale": COMPACTION_REDUCED_SCALE}
        for name in params.load_formulations()
    }
    plan = {
        "PH101_e15_full": {"formulation": "PH101_e15", "scale": 1.0, "threads": 2},
        **plan,
    }  # thesis scale: 2 YADE threads
    for name, p in plan.items():
        p["out"] = str(workdir / name)

    def one(item):
        name, p = item
        run = Path(p["out"])
        if finished_with(run, p) is not None or reuse_only:
            return name
        # a finished run with other parameters is moved aside, not overwritten (runfolder.lock.take_folder)
        res = run_script("compact.py", dict(p, overwrite=1), workdir / f"{name}.job")
        if res.returncode != 0:
            raise RuntimeError(f"compaction {name} failed; see {res.stdout_path}")
        return name

    def measure(item):
        # every tablet measured by the current code from its saved state (bridge.tablet_porosity)
        name, p = item
        if finished_with(Path(p["out"]), p) is not None:
            res = run_script("measure_compact.py", {"run": p["out"]}, workdir / f"{name}.measure")
            if res.returncode != 0:
                raise RuntimeError(f"measuring {name} failed; see {res.stdout_path}")

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(one, plan.items()))
        list(pool.map(measure, plan.items()))
    rows, missing = [], []
    for name, p in plan.items():
        if not finished_with(Path(p["out"]), p) is not None:
            missing.append(name)
            continue
        man = load_manifest(Path(p["out"]), required=True)
        f = params.load_formulation(p["formulation"])
        r = dict(man["results"])
        m = json.loads((Path(p["out"]) / "remeasure.json").read_text())
        r.update(
            porosity_voxel_final=m["porosity_voxel"],
            porosity_cylinder_final=m["porosity_cylinder"],
            tablet_radius_m=m["tablet_radius_m"],
        )
        d50 = params.load_dem().psd["PH101"].dem_d50
        rows.append(
            {
                "formulation": p["formulation"],
                "c_ccs_pct": round(100 * f.c_ccs, 1),
                "pressure_MPa": f.pressure / 1e6,
                "experimental_porosity_pct": 100 * f.experimental_porosity,
                "simulated_porosity_pct": round(100 * r["porosity_voxel_final"], 2),
                "sphere_volume_porosity_pct": round(100 * r["porosity_cylinder_final"], 2),
                # measured inside the tablet by bridge.tablet_porosity (its own box and radius); older remeasures: the
                # corner formula
                "voxel_in_cylinder_pct": round(
                    100
                    * m.get(
                        "porosity_in_cylinder",
                        porosity_inside_cylinder(
                            r["porosity_voxel_final"], voxel_box_corner_fraction(r["tablet_radius_m"], 2 * d50)
                        ),
                    ),
                    2,
                ),
                "particles": int(sum(r["particles"].values())),
                "dem_steps": man["dem_steps"],
                "wall_s": round(man["wall_s"], 1),
                "run": name,
                "git_commit": man["git_commit"][:12],
            }
        )
    return pd.DataFrame(rows), missing


def plot_compaction_curves(workdir: Path, table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from runfolder.files import save_figure

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for _, row in table.iterrows():
        c = pd.read_csv(workdir / row.run / "compaction.csv")
        c = c[c.phase.isin(["load", "unload"]) & (c.pressure_reported_Pa > 0)]
        ax.plot(
            c.pressure_reported_Pa / 1e6,
            100 * c.porosity_voxel,
            lw=1.2,
            ls="-" if "full" in row.run else "--",
            label=f"{row.run} ({row.particles})",
        )
        ax.plot([row.pressure_MPa], [row.experimental_porosity_pct], "k*", ms=8)
    ax.set_xlabel("compaction pressure (sum of both punches) [MPa]")
    ax.set_ylabel("voxel porosity (curve resolution 60) [%]")
    ax.set_title("DEM compaction (lines) and Table 5.8 porosity at Table 5.3 pressure (stars)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    save_figure(fig, path)
    plt.close(fig)


def _partial_bench_text(bench_dir: Path) -> str:
    """What an unfinished benchmark got to, read from its run folders (nothing is typed in)."""
    man = bench_dir / "default" / "manifest.json"
    log = bench_dir / "thesis" / "log.txt"
    if not (man.exists() and log.exists()):
        return "The schedule benchmark (`make bench-compaction`) has not been run yet."
    default_steps = json.loads(man.read_text())["dem_steps"]
    steps = [int(m.group(1)) for m in re.finditer(r"step\s+(\d+)", log.read_text())]
    phase = re.findall(r"-> (\w+) at step", log.read_text())
    return (
        "The schedule benchmark (`make bench-compaction`) has not completed: in its last attempt (stopped "
        f"unfinished) the thesis schedule's run had reached {max(steps):,} DEM steps, in phase "
        f"'{phase[-1] if phase else 'settle'}', while the whole default run on the same packing took "
        f"{default_steps:,} steps. The porosity comparison is still missing."
    )


def bench_paragraph() -> str:
    path = SECTIONS / "compaction_bench.csv"
    if not path.exists():
        return _partial_bench_text(PROJECT_ROOT / "runs" / "bench_compaction")
    b = pd.read_csv(path).set_index("schedule")
    t, d = b.loc["thesis"], b.loc["default"]
    return (
        "Schedule benchmark (`make bench-compaction`, `docs/validation/compaction_bench.csv`; 400 PH101 spheres, die "
        f"radius 0.35 mm, same seeded loose fill): the thesis schedule took {int(t.dem_steps):,} DEM steps and "
        f"{t.wall_s:.0f} s, the default {int(d.dem_steps):,} steps and {d.wall_s:.0f} s - "
        f"{t.dem_steps / d.dem_steps:.0f}x fewer steps; final voxel porosity {t.final_porosity_pct:.2f} % (thesis "
        f"schedule) against {d.final_porosity_pct:.2f} % (default), a difference of "
        f"{d.final_porosity_pct - t.final_porosity_pct:+.2f} percentage points. Both tablets are measured by the same "
        "code from their saved states (`yade_scripts/measure_compact.py`); a finished thesis-schedule run with the "
        "same parameters is reused by the benchmark (it says so when it does). (The runs may share the machine with "
        "other jobs, so the wall times are indicative; the step counts are not affected.)" + _in_die_text()
    )


def _in_die_text(bench_dir: Path = PROJECT_ROOT / "runs" / "bench_compaction") -> str:
    """The in-die porosities of the benchmark runs (where the thesis script saved its state), from their manifests."""
    vals = {}
    for name in ("thesis", "default"):
        man = bench_dir / name / "manifest.json"
        if man.exists():
            v = json.loads(man.read_text())["results"].get("porosity_voxel_in_die")
            if v is not None:
                vals[name] = 100 * v
    if len(vals) < 2:
        return ""
    return (
        f" In the die after unloading, where the thesis's script saved its tablet, the voxel porosity was "
        f"{vals['thesis']:.2f} % (thesis schedule) and {vals['default']:.2f} % (default), "
        f"{vals['default'] - vals['thesis']:+.2f} points."
    )


def compaction_section(workdir: Path, jobs: int = 2, reuse_only: bool = False) -> str:
    table, missing = compaction_runs(workdir, jobs, reuse_only)
    write_csv(
        SECTIONS / "compaction.csv",
        table[
            [
                "formulation",
                "c_ccs_pct",
                "pressure_MPa",
                "experimental_porosity_pct",
                "simulated_porosity_pct",
                "voxel_in_cylinder_pct",
                "particles",
                "dem_steps",
                "wall_s",
            ]
        ],
    )
    plot_compaction_curves(workdir, table, SECTIONS / "compaction_curves.png")
    table = table.assign(diff_pp=table.simulated_porosity_pct - table.experimental_porosity_pct)
    within = int((table.diff_pp.abs() <= 2.0).sum())
    shown = table[
        [
            "run",
            "formulation",
            "pressure_MPa",
            "experimental_porosity_pct",
            "simulated_porosity_pct",
            "diff_pp",
            "voxel_in_cylinder_pct",
            "sphere_volume_porosity_pct",
            "particles",
            "dem_steps",
            "wall_s",
            "git_commit",
        ]
    ]
    missing_text = (
        f"Not run yet (the command runs them): {', '.join(missing)}."
        if missing
        else "All planned runs are in the table."
    )
    shown_fmt = {
        "pressure_MPa": ".0f",
        "experimental_porosity_pct": ".1f",
        "simulated_porosity_pct": ".2f",
        "diff_pp": "+.2f",
        "voxel_porosity_pct": ".2f",
        "wall_s": ".0f",
    }
    return f"""## Compaction (Table 5.3 / 5.8)

Generated by `make validate-compaction` (`python -m campaigns.validation compaction`): the six
formulations of Table 5.3 at {COMPACTION_REDUCED_SCALE:g} of the thesis particle counts (die radius
{math.sqrt(COMPACTION_REDUCED_SCALE):.2f} mm) and PH101 at 15 % at full thesis scale, default
(fast) schedule (density scale 1e4, punch speed set for a predicted inertial number of 0.008), thesis Luding \
parameters (k1 = 1e4, kp = 1.4e5 N/m), pressure in the thesis's sum
convention. Numbers in `docs/validation/compaction.csv`; curves in `compaction_curves.png`.

"Simulated porosity" is the thesis's voxel porosity of the ejected, relaxed tablet (`voxelPorosity`,
resolution 200, in the tablet's bounding box shrunk by 2 D50 on each side; each box face at the third-outermost
sphere surface, so that a sphere pushed out of the edge at ejection does not widen it - measured from the saved
states by `yade_scripts/measure_compact.py`): the void fraction of the
space the union of spheres leaves free, which is what an experimental (mass and dimensions) porosity
measures for real particles. The naive volume porosity `1 - sum(V_sphere) / (pi R^2 H)` (R, H from the
sphere extents) is shown as `sphere_volume_porosity_pct`. It is biased both ways: every overlap is
counted twice, and the overlaps are huge at these pressures (a contact carries of the order of 1 N
against k1 = 1e4 N/m, an overlap comparable with the radius), which drives it below zero at 387 MPa;
protruding surface particles inflate R and H, which raises it at low pressure. It is not a usable
measure with the thesis's Luding parameters.

The thesis's voxel box - the tablet's bounding square shrunk by 2 D50 - reaches outside the cylinder
in its corners: for a 1 mm radius {100 * voxel_box_corner_fraction():.1f} % of the box area lies outside
the tablet and counts as pore; for the reduced die ({math.sqrt(COMPACTION_REDUCED_SCALE):.2f} mm) only
{100 * voxel_box_corner_fraction(math.sqrt(COMPACTION_REDUCED_SCALE) * 1e-3):.2f} %. `voxel_in_cylinder_pct`
removes that void, `(eps_box - f_corner) / (1 - f_corner)` with `f_corner` for each run's tablet
radius; it is what the thesis's definition measures inside the tablet, and it is most of the
difference between the full-scale and the reduced-scale PH101 15 % runs.

{md_table(shown, shown_fmt)}

{missing_text} Wall times were measured with other YADE jobs sharing the two cores, so they are
upper bounds; `git_commit` is the code each run used.

{within} of {len(table)} runs are within the 2-percentage-point target. No parameter was tuned to
these rows: k1 and kp are the thesis's calibrated values, the particle counts follow Table 5.4's
rule.

{bench_paragraph()}

![compaction curves](validation/compaction_curves.png)
"""


# --------------------------------------------------------------------------- disintegration

DISINTEGRATION_COLUMNS = [
    "formulation",
    "c_ccs_pct",
    "eps0_pct",
    "liquid_mode",
    "particles",
    "t_max_s",
    "t_star_max",
    "released_fraction",
    "dem_steps",
    "wall_s",
]


def disintegration_plan(compaction_dir: Path, workdir: Path, full_scale: bool = True) -> dict:
    """The validation disintegrations: every Table 5.3 formulation x {power law, model} on its reduced-scale
    validation compact, plus PH101 15 % with the power-law front on the full-scale compact.

    Every run uses the defaults of ``yade_scripts/disintegrate.py`` (quasi-static scheme, stop after the
    swelling maximum, at most 60 s) and ``resume=1``, so an interrupted validation continues where it stopped.
    """
    plan = {}
    for name in params.load_formulations():
        for mode in ("power_law", "model"):
            plan[f"{name}_{mode}_scale{COMPACTION_REDUCED_SCALE}"] = {
                "state": str(compaction_dir / f"{name}_scale{COMPACTION_REDUCED_SCALE}"),
                "liquid_mode": mode,
            }
    if full_scale:  # last: it takes hours
        plan["PH101_e15_power_law_full"] = {"state": str(compaction_dir / "PH101_e15_full"), "liquid_mode": "power_law"}
    for name, p in plan.items():
        p.update(out=str(workdir / name), resume=True)
    return plan


DISINTEGRATION_REPORTED = [
    "stop_reason",
    "swelling_max_um",
    "wetted_at_t_max",
    "t_max_thickness_s",
    "thickness_swelling_max_um",
    "thickness_max_confirmed",
    "porosity_box",
    "dt_safety",
    "radius_step_minor",
    "peak_rss_mb",
    "scheme_revisions",
    "git_commit",
]
"""Columns of the docs/validation.md table beyond the CSV's DISINTEGRATION_COLUMNS."""


def disintegration_runs(
    compaction_dir: Path,
    workdir: Path,
    jobs: int = 2,
    reuse_only: bool = False,
    only: str | None = None,
    threads: int = 1,
):
    """Run (or reuse) the validation disintegrations; returns the table and the names still missing.

    ``only`` (a substring of the run names) restricts what is *run*; the table reports every finished run.
    A run whose compact is missing is skipped and listed (``make validate-compaction`` makes them).
    """
    from concurrent.futures import ThreadPoolExecutor

    from launch.process import run_script

    plan = disintegration_plan(compaction_dir, workdir)

    def one(item):
        name, p = item
        if (
            reuse_only
            or finished_with(Path(p["out"]), p) is not None
            or (only and only not in name)
            or not (Path(p["state"]) / "manifest.json").exists()
        ):
            return
        res = run_script("disintegrate.py", p, workdir / f"{name}.job", threads=threads)
        if res.returncode != 0:
            print(f"disintegration {name} failed (exit {res.returncode}); see {res.stdout_path}", file=sys.stderr)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(one, plan.items()))
    rows, missing = [], []
    for name, p in plan.items():
        run = Path(p["out"])
        if not finished_with(run, p) is not None:
            missing.append(name)
            continue
        man = load_manifest(run, required=True)
        r = man["results"]
        f = params.load_formulation(man["compaction"]["formulation"])
        ts = pd.read_csv(run / "timeseries.csv")
        thick_t_max, thick_max, thick_confirmed = _thickness_maximum(
            run, man["parameters"].get("stop_rel_tol", 0.01), ts
        )
        wetted_at_max = float(np.interp(r["t_max_s"], ts["time_s"], ts["wetted_fraction"]))
        rows.append(
            {
                "formulation": man["compaction"]["formulation"],
                "c_ccs_pct": round(100 * f.c_ccs, 1),
                "eps0_pct": round(100 * r["eps0"], 2),
                "liquid_mode": p["liquid_mode"],
                "particles": int(sum(r["particles"].values())),
                "t_max_s": round(r["t_max_s"], 3),
                "t_star_max": round(r["t_star_max"], 5),
                "released_fraction": round(r["released_fraction_final"], 4),
                "dem_steps": man["dem_steps"],
                "wall_s": round(man["wall_s"], 1),
                "stop_reason": r["stop_reason"],
                "swelling_max_um": round(1e6 * r["swelling_max_m"], 2),
                "wetted_at_t_max": round(wetted_at_max, 3),
                "t_max_thickness_s": round(thick_t_max, 3),
                "thickness_swelling_max_um": round(1e6 * thick_max, 2),
                "thickness_max_confirmed": thick_confirmed,
                "run": name,
                # where eps0 was measured (disintegration.config: runs before the parameter used the thesis's box)
                "porosity_box": man["parameters"].get("porosity_box", "thesis"),
                "dt_safety": man["parameters"].get("dt_safety"),
                # the CCS particles' macro-step bound (None in runs before it existed: the main bound, 1 %)
                "radius_step_minor": man["parameters"].get("radius_step_minor") or man["parameters"].get("radius_step"),
                "peak_rss_mb": round(r["peak_rss_mb"]) if r.get("peak_rss_mb") else None,
                # numerics revision of every segment (disintegration.config.SCHEME_REVISION; unrecorded: 1)
                "scheme_revisions": "+".join(
                    str(v) for v in r.get("scheme_revisions_all_segments", [r.get("scheme_revision", 1)])
                ),
                "git_commit": man["git_commit"][:12],
            }
        )
    return pd.DataFrame(rows, columns=DISINTEGRATION_COLUMNS + ["run"] + DISINTEGRATION_REPORTED), missing


def _thickness_maximum(run: Path, rel_tol: float, ts: pd.DataFrame | None = None) -> tuple[float, float, bool]:
    """Time [s] and size [m] of the maximum of the two-face thickness swelling of a finished run, and whether
    it is confirmed (the runs stop on the front-face rule: a maximum in the last tenth of the run is not).
    ``ts``: the run's time series, if already read."""
    from measures.curves import swelling_maximum, thickness_swelling

    ts = pd.read_csv(run / "timeseries.csv") if ts is None else ts
    ok = np.isfinite(ts["front_probe_z_m"]) & np.isfinite(ts["back_probe_z_m"])
    if ok.sum() < 2:
        return math.nan, math.nan, False
    t = ts.loc[ok, "time_s"].to_numpy()
    h = thickness_swelling(ts.loc[ok, "front_probe_z_m"], ts.loc[ok, "back_probe_z_m"])
    t_max, h_max = swelling_maximum(t, h, rel_tol)
    return t_max, h_max, bool(t_max < t[0] + 0.9 * (t[-1] - t[0]))


def _thickness_note(table: pd.DataFrame) -> str:
    """Which runs' thickness maximum is not confirmed (in the last tenth of the run)."""
    if not len(table):
        return ""
    late = table[~table["thickness_max_confirmed"].astype(bool)]
    if not len(late):
        return ""
    names = ", ".join(f"{r.formulation} {r.liquid_mode}" for r in late.itertuples())
    return (
        f"The thickness is still rising in the last tenth of the run (`thickness_max_confirmed` false) in: {names}.\n\n"
    )


def eps0_in_cylinder(run: Path) -> float | None:
    """A disintegration run's initial voxel porosity with the box corners outside the tablet removed [-].

    The driver measures ``eps0`` in the thesis's box (the tablet's bounding square shrunk by
    ``voxel_box_shrink_d50`` D50), whose corners lie outside a wide tablet and count as pore
    (:func:`voxel_box_corner_fraction`); the tablet radius is the first row's ``tablet_radius_m``.
    None when the run folder lacks what is needed.
    """
    try:
        man = load_manifest(run, required=True)
        if man["parameters"].get("porosity_box", "thesis") == "in_cylinder":
            return float(man["results"]["eps0"])  # measured so already
        radius = float(pd.read_csv(run / "timeseries.csv", nrows=1)["tablet_radius_m"].iloc[0])
    except (OSError, KeyError, ValueError, IndexError):
        return None
    d50 = params.main_d50(man["compaction"]["formulation"])
    shrink = float(man["parameters"]["voxel_box_shrink_d50"]) * d50
    return porosity_inside_cylinder(float(man["results"]["eps0"]), voxel_box_corner_fraction(radius, shrink))


def _scale_text(table: pd.DataFrame, workdir: Path | None = None) -> str:
    """The thesis-scale PH101 15 % run beside its reduced-scale counterpart (same formulation and front), as
    measured."""
    if not len(table):
        return ""
    full = table[table["run"] == "PH101_e15_power_law_full"]
    red = table[table["run"] == f"PH101_e15_power_law_scale{COMPACTION_REDUCED_SCALE}"]
    if not (len(full) and len(red)):
        return ""
    f, r = full.iloc[0], red.iloc[0]
    cyl = None
    if workdir is not None:
        pair = (eps0_in_cylinder(workdir / f.run), eps0_in_cylinder(workdir / r.run))
        cyl = pair if None not in pair else None
    return (
        f"Thesis scale against reduced scale (PH101 15 %, power-law front): {f.particles} against {r.particles} "
        f"spheres, T*_max {f.t_star_max:.4g} against {r.t_star_max:.4g} (t_max {f.t_max_s:.3g} against "
        f"{r.t_max_s:.3g} s), front-face maximum {f.swelling_max_um:.0f} against {r.swelling_max_um:.0f} um reached "
        f"at {100 * f.wetted_at_t_max:.0f} % against {100 * r.wetted_at_t_max:.0f} % wetted, thickness maximum "
        f"{f.thickness_swelling_max_um:.0f} against {r.thickness_swelling_max_um:.0f} um "
        f"({'confirmed' if f.thickness_max_confirmed else 'not confirmed'} against "
        f"{'confirmed' if r.thickness_max_confirmed else 'not confirmed'}). The two are not a clean scale test: the "
        f"compacts' voxel porosity in the thesis's box is {f.eps0_pct:.1f} % against {r.eps0_pct:.1f} %"
        + (
            f" (inside the cylinder {100 * cyl[0]:.1f} % against {100 * cyl[1]:.1f} %: the full-scale box's corners "
            "lie outside the tablet, see the compaction section)"
            if cyl
            else " (see the compaction section)"
        )
        + f", and the runs differ in numerics (scheme revisions {f.scheme_revisions} against {r.scheme_revisions}, "
        f"dt_safety {f.dt_safety} against {r.dt_safety}).\n\n"
    )


def thesis_trends(table: pd.DataFrame) -> list[str]:
    """The chapter-5/6 trends of the time to maximum swelling, checked on the finished reduced-scale runs.

    Thesis (sections 5.3, 6.4, Figure 6.10): T*_max increases with decreasing porosity (PH101 10 % > 15 % > 22 %),
    and at about 15 % porosity the 8 % CCS tablet needs about twice the time of the 2 % one.
    """
    out = []
    reduced = table[~table["run"].str.endswith("_full")] if len(table) else table
    for mode in ("power_law", "model"):
        sub = reduced[reduced["liquid_mode"] == mode].set_index("formulation") if len(reduced) else reduced
        por = [f for f in ("PH101_e10", "PH101_e15", "PH101_e22") if f in sub.index]
        if len(por) >= 2:
            vals = [float(sub.loc[f, "t_star_max"]) for f in por]
            holds = all(a > b for a, b in zip(vals, vals[1:]))
            window = [
                f
                for f in por
                if "stop_reason" in sub.columns and sub.loc[f, "stop_reason"] != "swelling maximum passed"
            ]
            out.append(
                f"{mode}: T*_max "
                + " > ".join(f"{f}{'*' if f in window else ''} {v:.4g}" for f, v in zip(por, vals))
                + " expected (porosity ordering); "
                + ("it holds" if holds else "it does NOT hold")
                + (
                    " (* stopped at end_time: the largest swelling inside the window, not a confirmed maximum)."
                    if window
                    else "."
                )
            )
        else:
            out.append(
                f"{mode}: porosity ordering of T*_max not checkable yet ({len(por)} of the three PH101 runs finished)."
            )
        if {"PH101_CCS2", "PH101_CCS8"} <= set(sub.index):
            ratio = float(sub.loc["PH101_CCS8", "t_star_max"]) / float(sub.loc["PH101_CCS2", "t_star_max"])
            line = f"{mode}: T*_max(CCS 8 %) / T*_max(CCS 2 %) = {ratio:.2f} (thesis: about 2)"
            if "wetted_at_t_max" in sub.columns:
                w2, w8 = (float(sub.loc[f, "wetted_at_t_max"]) for f in ("PH101_CCS2", "PH101_CCS8"))
                line += (
                    f"; the front had wetted {100 * w8:.0f} % of the 8 % tablet at its front-face maximum, "
                    f"{100 * w2:.0f} % of the 2 % one"
                )
                if "t_max_thickness_s" in sub.columns:
                    t2, t8 = (float(sub.loc[f, "t_max_thickness_s"]) for f in ("PH101_CCS2", "PH101_CCS8"))
                    c2, c8 = (bool(sub.loc[f, "thickness_max_confirmed"]) for f in ("PH101_CCS2", "PH101_CCS8"))
                    if c2:  # an unconfirmed 8 % maximum is a lower bound of its time
                        line += (
                            "; on the two-face thickness the ratio of the times of maximum is "
                            f"{'' if c8 else 'at least '}{t8 / t2:.2f}"
                        )
            out.append(line + ".")
        else:
            out.append(f"{mode}: CCS 8 % / 2 % ratio not checkable yet.")
    return out


def rigid_drift(run: Path) -> dict:
    """How far a free tablet moved as a whole during a run, from its snapshots [um].

    Returns the largest distance from its start of the mean height of the particle centres
    (``centroid_drift_um``) and of the centre of physical mass (``mass_centroid_drift_um``, nan for
    snapshots without ``mass_kg``), and the largest distance of the top and bottom particle centres
    from theirs (``top_rise_um``, ``bottom_drop_um``).
    """
    from measures.probes import centroid_z

    run = Path(run)
    idx = pd.read_csv(run / "snapshots" / "index.csv")
    zc, zm, top, bot = [], [], [], []
    for f in idx["file"]:
        with np.load(run / f) as snap:
            pos = snap["position_m"]
            zc.append(centroid_z(pos))
            zm.append(centroid_z(pos, snap["mass_kg"]) if "mass_kg" in snap.files else math.nan)
            top.append(float(pos[:, 2].max()))
            bot.append(float(pos[:, 2].min()))
    zc, zm, top, bot = (np.asarray(v) for v in (zc, zm, top, bot))
    return {
        "centroid_drift_um": float(1e6 * np.max(np.abs(zc - zc[0]))),
        "mass_centroid_drift_um": float(1e6 * np.max(np.abs(zm - zm[0]))),
        "top_rise_um": float(1e6 * np.max(top - top[0])),
        "bottom_drop_um": float(1e6 * np.max(bot[0] - bot)),
    }


THICKNESS_RERUNS = PROJECT_ROOT / "runs" / "validation_thickness"
"""Reruns of validation runs with ``stop_measure = "thickness"`` (same compact and front, run to the thickness
maximum)."""


def thickness_rerun_text(workdir: Path, table: pd.DataFrame, reruns: Path = THICKNESS_RERUNS) -> str:
    """The finished thickness-stopped reruns, and for PH101 + 8 % CCS the 8 % / 2 % ratio of thickness T*_max
    against the 2 % run's confirmed thickness maximum (measured; empty without reruns)."""
    parts = []
    for man_path in sorted(reruns.glob("*/manifest.json")) if reruns.exists() else []:
        man = load_manifest(man_path.parent, required=True)
        r = man["results"]
        if man["parameters"].get("stop_measure") != "thickness":
            continue
        form, mode = man["compaction"]["formulation"], man["parameters"]["liquid_mode"]
        text = (
            f"{form} ({mode} front, {int(sum(r['particles'].values()))} spheres, run again to its thickness maximum: "
            "`"
            f"{man_path.parent.relative_to(PROJECT_ROOT) if man_path.is_relative_to(PROJECT_ROOT) else man_path.parent}"
            f"`): thickness maximum {1e6 * r['thickness_swelling_max_m']:.0f} um at {r['t_max_thickness_s']:.3g} s "
            f"(T* {r['t_star_max_thickness']:.4g}), front-face maximum {1e6 * r['swelling_max_m']:.0f} um at "
            f"{r['t_max_s']:.3g} s (T* {r['t_star_max']:.4g}), {man['dem_steps']:,} DEM steps, "
            f"{man['wall_s'] / 60:.0f} min"
        )
        ref = table[(table["formulation"] == "PH101_CCS2") & (table["liquid_mode"] == mode)] if len(table) else table
        if form == "PH101_CCS8" and len(ref) and bool(ref.iloc[0]["thickness_max_confirmed"]):
            ref_man = load_manifest(workdir / ref.iloc[0]["run"], required=True)["results"]
            t2 = float(
                normalised_time(
                    float(ref.iloc[0]["t_max_thickness_s"]), ref_man["diffusivity_for_t_star_m2_s"], ref_man["h0_m"]
                )
            )
            text += (
                f"; on the thickness, T*_max(CCS 8 %) / T*_max(CCS 2 %) = {r['t_star_max_thickness'] / t2:.2f} "
                "(thesis: about 2)"
            )
        parts.append(text + ".")
    return ("Thickness-stopped reruns: " + " ".join(parts) + "\n\n") if parts else ""


def _rigid_text(workdir: Path, table: pd.DataFrame) -> str:
    """Rigid-body position of the free tablets (rigid_drift of every finished run), as measured."""
    rows = []
    for r in table.itertuples():
        run = workdir / r.run
        if (run / "snapshots" / "index.csv").exists():
            rows.append(
                {
                    "run": r.run,
                    **{k: round(v, 1) for k, v in rigid_drift(run).items()},
                    "thickness_swelling_max_um": r.thickness_swelling_max_um,
                    "swelling_max_um": r.swelling_max_um,
                }
            )
    if not rows:
        return ""
    df = pd.DataFrame(rows)
    return (
        "Position of the tablet as a whole: the simulated tablet floats free, and a relaxed packing is in "
        "equilibrium wherever it sits, so how much of the expansion shows at the front face and how much at the back "
        "face is set by the relaxation's numerics, not by the physics (the DEM masses are numerical and local "
        "damping does not conserve momentum). Measured on the snapshots of every finished run: the mean height of "
        f"the particle centres stayed within {df.centroid_drift_um.max():.1f} um of its start (`centroid_drift_um`), "
        f"while the centre of physical mass moved by up to {df.mass_centroid_drift_um.max():.1f} um and the thickness "
        f"grew by up to {df.thickness_swelling_max_um.max():.0f} um (`top_rise_um`, `bottom_drop_um`: the largest "
        "rise of the highest and drop of the lowest particle centre). The front-face maximum of a free tablet "
        "depends on where this convention puts the tablet; the two-face thickness does not, and it is the quantity "
        "to set against a measurement that holds the back face.\n\n" + md_table(df)
    )


def wetted_porosity_comparison(run_dirs: dict) -> pd.DataFrame:
    """Wetted porosity from the pore cells (the thesis's, Eq. 6.x input) against the voxel porosity of the
    same wetted part, over the updates of each finished run where both were computed."""
    rows = []
    for name, d in run_dirs.items():
        ts_path = Path(d) / "timeseries.csv"
        if not ts_path.exists():
            continue
        ts = pd.read_csv(ts_path)
        both = ts.dropna(subset=["eps_wetted_cells", "porosity_voxel_wetted"])
        both = both[both.front_depth_m > 0]
        if both.empty:
            continue
        diff = both.eps_wetted_cells - both.porosity_voxel_wetted
        rows.append(
            {
                "run": name,
                "updates_compared": len(both),
                "eps_cells_mean_pct": round(100 * both.eps_wetted_cells.mean(), 2),
                "eps_voxel_mean_pct": round(100 * both.porosity_voxel_wetted.mean(), 2),
                "cells_minus_voxel_pp_mean": round(100 * diff.mean(), 2),
                "cells_minus_voxel_pp_min": round(100 * diff.min(), 2),
                "cells_minus_voxel_pp_max": round(100 * diff.max(), 2),
            }
        )
    return pd.DataFrame(rows)


def _wetted_text(workdir: Path, table: pd.DataFrame) -> str:
    runs = {r.run: workdir / r.run for r in table.itertuples()}
    bench = PROJECT_ROOT / "runs" / "bench_schemes" / "quasistatic"
    if bench.exists():
        runs["bench_schemes/quasistatic"] = bench
    cmp_ = wetted_porosity_comparison(runs)
    if cmp_.empty:
        return "Wetted porosity, cells against voxels: no finished run with both yet."
    return (
        "Wetted porosity, pore cells against voxels (every finished run, updates where both were computed): "
        "`eps_wetted_cells` is the thesis's per-cell porosity (solid angles of the four spheres of each Delaunay "
        "cell, cells with porosity in [0, 0.5] and inscribed radius <= 100 um, unweighted mean as the appendix "
        "script); `porosity_voxel_wetted` is `voxelPorosity`-style voxel counting of the union of spheres in the "
        "wetted slab. In these compacts neighbours overlap by a good fraction of their radius, and the solid-angle "
        "sum counts each overlap lens twice, so the cell porosity is biased low; the voxel value is the void "
        "fraction a mass-and-volume measurement would see. The model front uses "
        'the cells by default (`wetted_porosity = "cells"`, as the thesis) and the voxels with '
        '`wetted_porosity = "voxel"`.\n\n' + md_table(cmp_)
    )


def _progress_text(workdir: Path, missing: list) -> str:
    """Where the unfinished runs stand: the last row of each one's newest checkpoint (measured, not a result)."""
    from runfolder.checkpoint import latest_checkpoint

    parts = []
    for name in missing:
        ck = latest_checkpoint(workdir / name)
        if ck is None or not (ck / "timeseries.csv").exists():
            continue
        ts = pd.read_csv(ck / "timeseries.csv")
        if ts.empty:
            continue
        last = ts.iloc[-1]
        parts.append(
            f"{name} at t = {last.time_s:.2f} s (update {int(last['update'])}, {100 * last.wetted_fraction:.0f} % "
            f"wetted, front-face swelling {1e6 * last.swelling_m:.1f} um, {int(last.dem_steps)} DEM steps)"
        )
    return (" Checkpoints of the unfinished runs: " + "; ".join(parts) + ".") if parts else ""


def disintegration_section(
    compaction_dir: Path,
    workdir: Path,
    jobs: int = 2,
    reuse_only: bool = False,
    only: str | None = None,
    threads: int = 1,
) -> str:
    table, missing = disintegration_runs(compaction_dir, workdir, jobs, reuse_only, only, threads)
    write_csv(SECTIONS / "disintegration.csv", table[DISINTEGRATION_COLUMNS])
    done = f"{len(table)} of {len(table) + len(missing)} planned runs are finished."
    todo = (
        f" Not finished yet (the command runs them, resuming from their checkpoints): {', '.join(missing)}."
        if missing
        else ""
    )
    todo += _progress_text(workdir, missing)
    body = md_table(table[DISINTEGRATION_COLUMNS + DISINTEGRATION_REPORTED]) if len(table) else "(no finished run yet)"
    trends = "\n".join(f"- {t}" for t in thesis_trends(table))
    return f"""## Disintegration (Table 5.3 formulations, power-law and model fronts)

Generated by `make validate-disintegration` (`python -m campaigns.validation disintegration`): every
Table 5.3 formulation on its reduced-scale validation compact ({COMPACTION_REDUCED_SCALE:g} of the thesis
particle counts, from `make validate-compaction`) with the power-law front of Table 5.6 and with the
chapter-6 model front (z from Table 6.4), plus PH101 15 % with the power-law front on the full-scale
compact; quasi-static default scheme, stopped once the front-face swelling has passed its maximum (or at
60 s). `t_max_s` is the time of the swelling maximum, `t_star_max` = t_max D / H0^2 (Eq. 5.14),
`released_fraction` the share of spheres without contacts at the end. Numbers in
`docs/validation/disintegration.csv`.

{body}

{done}{todo}

{_thickness_note(table)}{thickness_rerun_text(workdir, table)}{_scale_text(table, workdir)}\
`t_max_s` and `swelling_max_um` are of the front-face swelling, which is what the thesis's DEM records
(section 5.2.3); `wetted_at_t_max` is the fraction of particles the front had reached at that time. The simulated \
tablet floats free, so swelling deep in the tablet also pushes the back face
down; `t_max_thickness_s` and `thickness_swelling_max_um` are the maximum of the thickness between the
front- and back-face probes (`measures.curves.thickness_swelling`, computed from each run's time series with
the same 1 % tolerance), the closer analogue of the flow-cell signal, which the thesis says reflects both faces.

`eps0_pct` is the initial voxel porosity as each run measured it, in the box named by `porosity_box`: "thesis" is the
thesis's box, whose corners reach outside the cylindrical tablet and count as pore (every run here predates the
`in_cylinder` default; the thesis-scale paragraph above gives the difference).
`peak_rss_mb` is the peak memory of the run's (last) YADE process, recorded since 2026-12-13 (empty for older runs).
`dt_safety` is the relaxation time-step factor of each run (0.45 since e176d94; 0.3 before: the schemes
section measures what the difference costs and changes). `radius_step_minor` is the macro-step
bound of the CCS particles (4 % since 42a2869, see the schemes section; it does not act in the PH101-only
runs; runs from before it existed show the main bound, 1 %, which then held for the CCS particles too). \
`scheme_revisions` lists the quasi-static numerics of every
segment of a run: 1 kept the DEM time step its process started with, 2 recomputes it from the growing
masses after every update (about 2x larger once CCS particles have swollen; a run resumed under
revision 1 also restarted with the larger step, which on PH101 + 2 % CCS halved the relaxation steps per
update with the same swelling to 0.01 um), 3 also ends a relaxation once the mean residual force is below
`relax_tol` x 0.1 x the compact's mean contact force (`relax_force_floor`: in the loosened CCS tablets
the contact forces fell to 1e-4 of the compact's and revision 2's relaxations hit their 5,000-step cap; from
the PH101 + 5 % CCS checkpoint at 15.5 s the floor took 300-375 steps per update for the same front-face
swelling to 0.006 um). Runs that started before b814d90 stopped
without the rule's minimum wait of one particle swelling time after the maximum (`stop_min_hold`, which only
matters when the maximum comes early, as in thin tablets). The thesis reports these times only
as trends (Figures 5.7, 6.10); they are checked on the finished runs:

{trends}

{_rigid_text(workdir, table)}

{_wetted_text(workdir, table)}
"""


def schemes_section(bench_dir: Path = PROJECT_ROOT / "runs" / "bench_schemes") -> str:
    """Disintegration schemes: convergence of the quasi-static default and the thesis's real-time scheme
    (``make bench``)."""
    path = SECTIONS / "schemes.csv"
    if not path.exists():
        return "## Disintegration schemes\n\nThe scheme benchmark (`make bench`) has not been run yet.\n"
    df = pd.read_csv(path).set_index("scheme")
    q = df.loc["quasistatic"]
    comp = (
        load_manifest(bench_dir / "compact", required=True)
        if (bench_dir / "compact" / "manifest.json").exists()
        else None
    )
    final = {}
    for name in df.index:
        ts_path = bench_dir / name / "timeseries.csv"
        if ts_path.exists():
            final[name] = 1e6 * float(pd.read_csv(ts_path)["swelling_m"].iloc[-1])
    table = df.reset_index()
    table["final_swelling_um"] = [final.get(n, np.nan) for n in table["scheme"]]
    table["t_star_max_change_pct"] = 100 * (table["t_star_max"] / q.t_star_max - 1)
    conv = {
        n: (df.loc[n, "rmse_vs_quasistatic"], 100 * abs(df.loc[n, "t_star_max"] / q.t_star_max - 1))
        for n in ("quasistatic_half_step", "quasistatic_half_tol")
        if n in df.index
    }
    ok = all(r < 0.05 and t < 5 for r, t in conv.values())
    rt = [n for n in ("realtime_1e5", "realtime_5e4", "realtime_1e4") if n in df.index]
    ratio = df.loc["realtime_1e5", "dem_steps"] / q.dem_steps if "realtime_1e5" in df.index else float("nan")
    lines = [
        "## Disintegration schemes (quasi-static default against the thesis's real-time scheme)",
        "",
        "Generated by `make bench` (`python -m benchmarks.schemes`) and `python -m campaigns.validation schemes`: "
        f"one compact of {int(q.particles)} PH101 spheres (PH101 22 % formulation, power-law front of Table 5.6"
        + (f", compact voxel porosity {100 * comp['results']['porosity_voxel_final']:.1f} %" if comp else "")
        + f"), every scheme over the same {q.physical_time_s:g} s of physical time. `rmse_vs_quasistatic` is the "
        "RMSE of the front-face swelling divided by the default run's maximum, on a common time grid; "
        "`t_star_max` is T* = t D / H0^2 (Eq. 5.14) at the largest swelling reached in the window. Numbers in "
        "`docs/validation/schemes.csv`, curves in `schemes.png`.",
        "",
        md_table(
            table[
                [
                    "scheme",
                    "particles",
                    "physical_time_s",
                    "dem_steps",
                    "wall_s",
                    "t_star_max",
                    "t_star_max_change_pct",
                    "rmse_vs_quasistatic",
                    "final_swelling_um",
                ]
            ]
        ),
        "",
        "Convergence of the default: "
        + "; ".join(
            f"{n.replace('quasistatic_', '')}: RMSE {r:.3f}, T*_max changed by {t:.1f} %" for n, (r, t) in conv.items()
        )
        + (" - both within the 5 % criteria." if ok else " - NOT within the 5 % criteria."),
        "",
        f"DEM steps: the thesis's real-time scheme with 1e5-step updates took {ratio:.0f}x the default's steps over "
        "the same physical time."
        if np.isfinite(ratio)
        else "",
        "",
        "Real-time sensitivity to the radius-update interval: "
        + ", ".join(
            f"{n.split('_')[1]} steps: RMSE {df.loc[n, 'rmse_vs_quasistatic']:.3f}, final swelling "
            f"{final.get(n, float('nan')):.2f} um"
            for n in rt
        )
        + f" (quasi-static: {final.get('quasistatic', float('nan')):.2f} um).",
        "",
        "Why they differ: in the real-time scheme every radius update is a jump - all wetted particles grow at once "
        "by what they would have absorbed over the whole interval - and the packing answers dynamically (thesis mass "
        "scaling, light damping): the overlap injected at each jump is far larger than the elastic overlaps of the "
        "compact (mean contact force / k1, a fraction of a micrometre), it is pushed out with overshoot and plastic "
        "damage, and the next jump arrives before the packing has settled. "
        + (
            f"Here the thesis's interval of 1e5 steps (0.1 s) ends {final['realtime_1e5'] / final['quasistatic']:.2f} "
            "times as high as the converged quasi-static default, 1e4 steps (0.01 s) "
            f"{final['realtime_1e4'] / final['quasistatic']:.2f} times; "
            if {"realtime_1e5", "realtime_1e4", "quasistatic"} <= set(final)
            else ""
        )
        + (
            f"the quasi-static scheme with doubled step bounds overshoots the same way "
            f"({final['quasistatic_double_step'] / final['quasistatic']:.2f} times). "
            if {"quasistatic_double_step", "quasistatic"} <= set(final)
            else ""
        )
        + "The quasi-static scheme grows the particles in bounded increments and lets the packing reach force "
        "balance after each, so the answer stops depending on the step; the real-time scheme approaches it as its "
        "update interval shrinks, at the full cost of physical-time stepping. (The Figure 5.3 claim that the "
        "interval barely matters is not what we measure on this compact.)",
        "",
        _relaxation_text(df, bench_dir),
        "",
        _window_text(df, q),
        "",
        _minor_step_text(),
        "",
        "The formulation runs at >= 3,000 particles and at thesis scale are in the disintegration section.",
        "",
        "![schemes](validation/schemes.png)",
    ]
    return "\n".join(lines) + "\n"


def _relaxation_text(df: pd.DataFrame, bench_dir: Path) -> str:
    """The relaxation's time step and numerical masses (rows quasistatic_dt_safety_0.3, quasistatic_equal_mass*)."""
    from measures.curves import rmse_on_grid

    parts = []
    q = df.loc["quasistatic"]
    if "quasistatic_dt_safety_0.3" in df.index:
        r = df.loc["quasistatic_dt_safety_0.3"]
        parts.append(
            f"Time step of the relaxation: `dt_safety` 0.3 (the default before) took {r.dem_steps / q.dem_steps:.2f}x "
            f"the DEM steps of the default 0.45 for a curve {100 * r.rmse_vs_quasistatic:.2f} % RMSE away."
        )
    if {"quasistatic_equal_mass", "quasistatic_equal_mass_half_step"} <= set(df.index):
        e = df.loc["quasistatic_equal_mass"]
        ts = {
            n: pd.read_csv(bench_dir / n / "timeseries.csv")
            for n in ("quasistatic_equal_mass", "quasistatic_equal_mass_half_step")
            if (bench_dir / n / "timeseries.csv").exists()
        }
        own = ""
        if len(ts) == 2:
            a, b = ts["quasistatic_equal_mass"], ts["quasistatic_equal_mass_half_step"]
            smax = float(np.nanmax(a["swelling_m"]))
            half_step_rmse = rmse_on_grid(
                a["time_s"], a["swelling_m"].fillna(0) / smax, b["time_s"], b["swelling_m"].fillna(0) / smax
            )
            own = f"; its own half-step check gives {100 * half_step_rmse:.1f} % RMSE"
        parts.append(
            f'Equal numerical masses (`relax_mass = "equal"`) need {q.dem_steps / e.dem_steps:.2f}x fewer steps than '
            f"the default but move the curve by {100 * e.rmse_vs_quasistatic:.1f} % RMSE{own}, so they stay an option."
        )
    if "quasistatic_no_floor" in df.index:
        r = df.loc["quasistatic_no_floor"]
        res = load_manifest(bench_dir / "quasistatic", required=True)["results"]
        parts.append(
            "Force floor of the relaxation (`relax_force_floor`, scheme revision 3): without it (revision 2's "
            f"criterion) the bench takes {r.dem_steps / q.dem_steps:.2f}x the DEM steps of the default for a curve "
            f"{100 * r.rmse_vs_quasistatic:.2f} % RMSE away; the floor ended {res.get('relaxations_floored', 0)} of "
            f"the default's {res['updates']} relaxations (it acts once the tablet has loosened, see the "
            "disintegration section)."
        )
    return " ".join(parts)


def _minor_step_text(path: Path | None = None) -> str:
    """The macro-step bound of the minor (disintegrant) particles, from ``make bench-minor-step``."""
    path = SECTIONS / "minor_step.csv" if path is None else path
    if not path.exists():
        return "The benchmark of the disintegrant's macro-step bound (`make bench-minor-step`) has not been run yet."
    m = pd.read_csv(path).set_index("run")
    ref = m.loc["reference"]
    lines = [
        "### Macro-step bound of the disintegrant particles (`radius_step_minor`)",
        "",
        "A freshly wetted CCS particle grows about 20x faster, relative to its size, than PH101 (Eq. 5.4 at onset), "
        "so a bound of 1 % radius change for every particle cuts the macro steps to milliseconds while the front "
        "wets new CCS particles. `make bench-minor-step` (`python -m benchmarks.minor_step`) swells one compact of "
        f"{int(ref.particles)} spheres of PH101 + 8 % CCS for {ref.physical_time_s:g} s of power-law front with "
        "coarser bounds for the CCS particles only (`docs/validation/minor_step.csv`; `rmse_vs_reference` against "
        "the 1 % run, normalised by its maximum):",
        "",
        md_table(m.reset_index()),
        "",
    ]
    from disintegration.config import DEFAULTS

    default = f"minor_{round(100 * DEFAULTS['radius_step_minor'])}pct"
    if default in m.index:
        d = m.loc[default]
        lines.append(
            f"The default, {100 * DEFAULTS['radius_step_minor']:g} %, needs {ref.updates / d.updates:.1f}x fewer "
            f"updates and {ref.wall_s / d.wall_s:.1f}x less wall time than 1 % for a curve "
            f"{100 * d.rmse_vs_reference:.1f} % RMSE away"
            + (
                f"; halving all its bounds changes it by {100 * d.rmse_vs_half_step:.1f} % RMSE"
                if np.isfinite(d.rmse_vs_half_step)
                else ""
            )
            + "."
        )
    lines += ["", "![minor step](validation/minor_step.png)"]
    return "\n".join(lines)


def _window_text(df: pd.DataFrame, q) -> str:
    """Which scheme curves peak inside the benchmark window and which are still rising at its end."""
    end = df["t_star_max"].max()
    peaked = [n for n in df.index if df.loc[n, "t_star_max"] < 0.99 * end]
    rising = [n for n in df.index if n not in peaked]
    text = (
        f"T*_max: {', '.join(rising)} are still rising at the end of the {q.physical_time_s:g} s window, so their "
        "`t_star_max` is the window's end"
    )
    if peaked:
        values = ", ".join(f"{df.loc[n, 't_star_max']:.4g}" for n in peaked)
        text += f"; {', '.join(peaked)} peaked inside it (T*_max {values})"
    return (
        text + ". The T*_max criterion of the convergence check is therefore weak here: the swelling maximum of the "
        "converged scheme needs several particle swelling times (r0^2 / (f_w D), about 8 s for PH101), and the "
        "real-time runs cannot be taken that far on this machine (two million DEM steps per 2 s)."
    )


def main(argv=None) -> int:
    interrupt_on_signals()  # Ctrl-C / SIGTERM end the running YADE processes at once
    ap = argparse.ArgumentParser(prog="python -m campaigns.validation")
    ap.add_argument("section", choices=["foundation", "compaction", "disintegration", "schemes", "assemble"])
    ap.add_argument(
        "--workdir",
        type=Path,
        default=PROJECT_ROOT / "runs" / "validation_compaction",
        help="compaction runs (input of the disintegration section)",
    )
    ap.add_argument("--disintegration-workdir", type=Path, default=PROJECT_ROOT / "runs" / "validation_disintegration")
    ap.add_argument("--only", default=None, help="disintegration: run only the runs whose name contains this")
    ap.add_argument("--threads", type=int, default=1, help="disintegration: YADE threads per run")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--reuse-only", action="store_true", help="report finished runs only, run nothing new")
    ap.add_argument(
        "--dem-params",
        choices=params.DEM_PARAMS,
        default="thesis",
        help="compaction: the Luding set (thesis: the thesis's section; calibrated: its own)",
    )
    args = ap.parse_args(argv)
    if args.section == "foundation":
        print(f"wrote {write_section('foundation', foundation_section())}")
    elif args.section == "compaction" and args.dem_params != "thesis":
        from . import compaction_validation as cv

        missing = cv.run_plan(args.dem_params, jobs=args.jobs, reuse_only=args.reuse_only)
        print(f"wrote {write_section(f'compaction_{args.dem_params}', cv.section(args.dem_params, missing=missing))}")
    elif args.section == "compaction":
        print(f"wrote {write_section('compaction', compaction_section(args.workdir, args.jobs, args.reuse_only))}")
    elif args.section == "disintegration":
        section_text = disintegration_section(
            args.workdir, args.disintegration_workdir, args.jobs, args.reuse_only, args.only, args.threads
        )
        print(f"wrote {write_section('disintegration', section_text)}")
    elif args.section == "schemes":
        print(f"wrote {write_section('schemes', schemes_section())}")
    else:
        print(f"wrote {assemble()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
