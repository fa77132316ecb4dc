"""The compaction validation with the thesis's Luding set (Table 5.3 / 5.8): the runs, the curves and the section
(``python -m campaigns.validation compaction``)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pandas as pd

import params
from measures.voxels import porosity_inside_cylinder, voxel_box_corner_fraction
from runfolder.files import PROJECT_ROOT, write_csv
from runfolder.manifest import finished_with, load_manifest

from ..sections import SECTIONS, SectionWouldLose, md_table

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
    """The section from the finished runs; refused (:class:`~campaigns.sections.SectionWouldLose`) before anything
    is written while a run of the committed table has no finished folder here (its paragraphs and curves are
    computed from the folders)."""
    table, missing = compaction_runs(workdir, jobs, reuse_only)
    committed = SECTIONS / "compaction.csv"
    if missing and committed.exists():
        done = set(pd.read_csv(committed)["formulation"])
        lost = [m for m in missing if m.split(f"_scale{COMPACTION_REDUCED_SCALE}")[0] in done]
        if lost:
            raise SectionWouldLose(
                f"{len(lost)} of the committed table's compactions have no finished folder under {workdir} "
                f"({', '.join(lost)}): regenerate the section where the runs are, or run them again "
                "(`make validate-compaction`); nothing was written."
            )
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
