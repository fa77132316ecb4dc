"""The break-up study (issue 22): the wet-bond model on the validation formulations, its convergence and cost.

The wet-bond model (:mod:`disintegration.bonds`) has two numbers the thesis never measured: the wet
factor (the adhesion a fully wetted compaction bond keeps, over its dry Luding ``kc``) and the time
constant of the weakening.  This campaign runs the validation formulations - PH101 at 10, 15 and 22 %
porosity, PH101 + 2, 5 and 8 % CCS - under a few settings of the two (:data:`SETTINGS`, chosen before any
run, none per formulation), each to its disintegration (the largest fragment below 10 % of the mass) or
``END_TIME``, and reports the disintegration time, the time to 50 % carried away, the largest fragment at
the end and T*_max, and the ranking each setting gives.

What it is compared with (qualitatively, the thesis cites it; section 6.4): disintegration time against
CCS content has a minimum around 5-6 % (slower below 3 % and above 6 %), immediate-release tablets
disintegrate within minutes, and more porous tablets take up the liquid faster.

The convergence check of the quasi-static scheme with the model on (half every macro-step bound, half
the relaxation tolerance; 5 % on the disintegration time) and the cost against the model off (DEM steps
and wall time per physical second over the same window) run on a small tablet (:data:`SMALL`).

``python -m campaigns.break_up run`` runs what is missing (resumable), ``report`` writes
``docs/validation/break_up.csv``, ``break_up_convergence.csv`` and the section from the finished runs,
listing the pending ones.  ``make validate-break-up``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from disintegration.config import DEFAULTS
from runfolder.files import PROJECT_ROOT, write_csv

from . import plans
from .plans import Record, finished, run_one
from .sections import SECTIONS, md_table

WORKDIR = PROJECT_ROOT / "runs" / "break_up"
CSV = SECTIONS / "break_up.csv"
CONVERGENCE_CSV = SECTIONS / "break_up_convergence.csv"
DIAGNOSTICS_CSV = SECTIONS / "break_up_diagnostics.csv"
FORMULATIONS = ("PH101_e10", "PH101_e15", "PH101_e22", "PH101_CCS2", "PH101_CCS5", "PH101_CCS8")
SCALE, SEED = 0.1, 1
"""The study's tablets: the ccs_trend campaign's scale and seed (1,083-1,214 spheres for the CCS blends)."""
END_TIME = 90.0
"""Physical time [s] a run stops at if it has not disintegrated (the front needs about 20 s through these
tablets; the thesis's experiments of chapter 5 ran 60-120 s)."""
SETTINGS = {
    "w0_tau0.5": {"wet_bond_factor": 0.0, "wet_bond_time": 0.5},
    "w0_tau5": {"wet_bond_factor": 0.0, "wet_bond_time": 5.0},
    "w0.3_tau0.5": {"wet_bond_factor": 0.3, "wet_bond_time": 0.5},
}
"""Wet factor x time constant, chosen before any run: bonds that dissolve quickly or slowly (a fraction of
a PH101 particle's swelling time, r^2/D ~ 3 s, and a few of them), and bonds that keep 30 %."""
BASE = {
    "liquid_mode": "model",
    "wet_bonds": True,
    "stop": "disintegrated",
    "end_time": END_TIME,
    "snapshot_interval": 5.0,
    "resume": True,
}
SMALL = {"formulation": "PH101_CCS8", "n_particles": {"PH101": 280, "CCS": 20}, "die_radius": 0.25e-3, "seed": 5}
"""The convergence tablet: 300 spheres of PH101 + 8 % CCS by count in a 0.25 mm die (as the YADE tests')."""
SMALL_SETTING = "w0_tau0.5"
REPLICATE_SEEDS = (6, 7, 8)
"""Further packings of the small tablet (its fill seed) for the static rule's convergence check, added after the
check on seed 5 missed by amounts comparable to that tablet's own spread, and fixed before any of their runs.
The criterion, also fixed before them: the mean over the four seeds of each run's change against its own
seed's default within 5 %, with its standard error beside it; where the mean is within 5 % but not two
standard errors from it, the check is reported as undecided at this number of seeds."""
MORE_SEEDS = (9, 10, 11, 12)
"""Four packings more, added after the four-packing check was undecided for the half tolerance (the criterion's
answer to that is more packings); how many was chosen then, before their runs.  The verdict is reported over
the first four (as fixed) and over all eight."""


def _tied(relax_tol: float) -> dict:
    """A relaxation tolerance with the hold threshold following it, as before ``hold_force_fraction`` existed
    (the runs planned then keep what they ran: :data:`disintegration.config.PREDATES`)."""
    return {"relax_tol": relax_tol, "hold_force_fraction": relax_tol * DEFAULTS["relax_force_floor"]}


QUARTER_TOL = _tied(DEFAULTS["relax_tol"] / 4)
"""A diagnostic on every packing, added after the half tolerance moved three of the first four by +5 to +6 %:
whether the disintegration time settles as the relaxation tolerance goes to zero (not part of the verdict)."""
TIGHTER_CHECK = {"default": "_half_tol", "half_step": "_half_tol_half_step", "half_tol": "_quarter_tol"}
"""The same check at half the relaxation tolerance (added after the eight-packing check left the half tolerance
undecided with seven of eight packings moved +3 to +7 %, so chosen after seeing results): the half-tolerance runs
are its default, the quarter-tolerance runs its half tolerance, and each packing gets a run with every macro-step
bound halved at that tolerance; the same criterion."""
TIGHTER_PREFIX = "static_tol{:g}_".format(DEFAULTS["relax_tol"] / 2)
"""Run-name prefix of the study at the tighter check's tolerance."""
FIXED_HOLD = "_half_tol_fixed_hold"
"""The half tolerance with the hold threshold fixed at its default (``hold_force_fraction``, 0.004 of the mean
contact force), on every packing: added after the checks above showed each halving of the tolerance moving the
time by +3.5 and +4.5 % with no sign of settling, and the hold threshold (the relaxation's force resolution, 190
times the drag on this tablet) halving with it; so chosen after seeing results.  The threshold became a
parameter of its own, at the value every default-tolerance run had used, so the default runs (and the study's)
are unchanged; this check separates the relaxation's accuracy from the threshold's value."""
VARIANT_RUNS = {
    "half_step": "_half_step",
    "half_tol": "_half_tol",
    "quarter_tol": "_quarter_tol",
    "half_tol_half_step": "_half_tol_half_step",
    "fixed_half_tol": FIXED_HOLD,
}
CHECKS = {
    "tied": {"half_step": "_half_step", "half_tol": "_half_tol"},
    "tighter": TIGHTER_CHECK,
    "fixed": {"half_step": "_half_step", "half_tol": FIXED_HOLD},
}
"""The ensemble checks on the packings, each (default, half step, half tolerance) by run suffix (default: ""):
``tied`` as first run (the hold threshold followed the tolerance), ``tighter`` the same at half the tolerance
(:data:`TIGHTER_CHECK`), ``fixed`` with the hold threshold fixed (:data:`FIXED_HOLD`), the check of the
default since."""


FIXED_SEEDS = tuple(range(13, 21))
"""Eight packings more for the check with the hold threshold fixed (:data:`FIXED_HOLD`; sixteen in all), each with
its default, half step and fixed-threshold half tolerance: added after three of that check's first eight packings
had finished (-7.5, +5.7, +3.5 %); with about 5 % between packings, eight decide only a mean within about 1 %.  How
many was chosen then, before their runs."""


LARGER_FORMULATION = "PH101_e15"
LARGER_SEEDS = (SEED, 2, 3, 4, 5, 6)
"""The static rule's check on a larger tablet: the study's PH101 15 % tablet (0.1 scale, 1,034 spheres), setting
:data:`SMALL_SETTING`, filled with these seeds, each with its default, every macro-step bound halved and the
relaxation tolerance halved (the hold threshold fixed, as in the default since :data:`FIXED_HOLD`); the criterion
of :data:`REPLICATE_SEEDS`.  Added on 2026-12-18 after the sixteen packings of the 300-sphere tablet had left the
half tolerance undecided (+3.4 +- 0.9 %, bound 5.1 %): on a tablet three times larger one break-up event is a
smaller share of the mass, so the spread between packings should be smaller.  The formulation (the cheapest
middle porosity of the study), the six packings and the criterion were fixed before any of its runs; no packings
are added after its verdict.  Seed 1's default has the study's parameters but a run of its own."""
LARGER_CSV = SECTIONS / "break_up_larger.csv"


def larger_compact_name(seed: int) -> str:
    return compact_name(LARGER_FORMULATION) + ("" if seed == SEED else f"_seed{seed}")


def larger_name(seed: int, variant: str = "") -> str:
    """The larger tablet's run of fill seed ``seed`` (``variant``: "", "_half_step" or "_half_tol")."""
    return f"static_larger_seed{seed}{variant}"


def seeds_of_the_small_tablet() -> tuple[int, ...]:
    """The packings of the first checks (tied, tighter, quarter tolerance)."""
    return (SMALL["seed"],) + REPLICATE_SEEDS + MORE_SEEDS


def packings(check: str = "tied") -> tuple[int, ...]:
    """The packings of one ensemble check (:data:`CHECKS`)."""
    return seeds_of_the_small_tablet() + (FIXED_SEEDS if check == "fixed" else ())


def small_compact_name(seed: int) -> str:
    return "compact_small" if seed == SMALL["seed"] else f"compact_small_seed{seed}"


def replicate_name(seed: int, variant: str = "") -> str:
    """The static rule's small-tablet run of fill seed ``seed`` (``variant``: "" or a :data:`VARIANT_RUNS` suffix)."""
    return f"static_small{variant}" if seed == SMALL["seed"] else f"static_small_seed{seed}{variant}"


def compact_name(formulation: str) -> str:
    return f"compact_{formulation}_scale{SCALE:g}_thesis"


def compaction_plan(workdir: Path = WORKDIR) -> dict:
    plan = {
        compact_name(f): {
            "formulation": f,
            "scale": SCALE,
            "seed": SEED,
            "dem_params": "thesis",
            "out": str(workdir / compact_name(f)),
        }
        for f in FORMULATIONS
    }
    for seed in packings("fixed"):
        name = small_compact_name(seed)
        plan[name] = dict(SMALL, seed=seed, voxel_box_shrink_d50=0.5, curve_voxel_resolution=0, out=str(workdir / name))
    for seed in LARGER_SEEDS[1:]:
        name = larger_compact_name(seed)
        plan[name] = dict(plan[compact_name(LARGER_FORMULATION)], seed=seed, out=str(workdir / name))
    return {k: dict(v, resume=True) for k, v in plan.items()}


def _halved(what: str) -> dict:
    """The convergence check's parameters (disintegration.config ``halved``): every macro-step bound, or
    the relaxation tolerance, halved from the defaults."""
    if what == "step":
        return {k: DEFAULTS[k] / 2 for k in ("radius_step", "radius_step_minor", "front_step_d50", "dt_max", "dt_min")}
    if what == "tol_fixed":  # the hold threshold stays at its default (FIXED_HOLD)
        return {"relax_tol": DEFAULTS["relax_tol"] / 2}
    return _tied(DEFAULTS["relax_tol"] / 2)


LARGER_VARIANTS = {"": {}, "_half_step": _halved("step"), "_half_tol": _halved("tol_fixed")}
"""The larger tablet's runs per packing: run-name suffix -> what differs from its default."""


def disintegration_plan(workdir: Path = WORKDIR) -> dict:
    """Run name -> disintegrate.py parameters, in run order.

    First the runs of the first hold rule (``hold_rule = "pressed"``, the model's first version): the small
    tablet's convergence runs and the first setting over every formulation, kept as they finished (its
    convergence check failed, so its other settings were not run).  Then the force rule (the default since),
    prefixed ``force_``: the small tablet's convergence runs, then every setting over every formulation."""
    plan = {}
    small = dict(
        BASE, **SETTINGS[SMALL_SETTING], state=str(workdir / "compact_small"), end_time=30.0, hold_rule="pressed"
    )
    plan["small"] = dict(small, out=str(workdir / "small"))
    plan["small_half_step"] = dict(small, **_halved("step"), out=str(workdir / "small_half_step"))
    plan["small_half_tol"] = dict(small, **_halved("tol"), out=str(workdir / "small_half_tol"))
    # added after the half-step run missed the 5 % criterion (+8.0 %): a quarter step, to see whether the step
    # converges, and a 2 % shorter DEM step, the spread of the chaotic path itself (as in the speed study)
    quarter = {k: v / 2 for k, v in _halved("step").items()}
    plan["small_quarter_step"] = dict(small, **quarter, out=str(workdir / "small_quarter_step"))
    plan["small_dt_safety_0.44"] = dict(small, dt_safety=0.44, out=str(workdir / "small_dt_safety_0.44"))
    # added after the half step moved the time by +8 % and the shorter DEM step by -0.7 %: radius jumps that the
    # relaxation overshoots break weakened bonds for good, so growth inside the relaxation (continuation)
    grow = {"growth_steps": 100}
    plan["small_growth"] = dict(small, **grow, out=str(workdir / "small_growth"))
    plan["small_growth_half_step"] = dict(small, **grow, **_halved("step"), out=str(workdir / "small_growth_half_step"))

    def study(prefix, setting, extra):
        for f in FORMULATIONS:
            name = f"{prefix}{setting}_{f}"
            plan[name] = dict(
                BASE, **SETTINGS[setting], **extra, state=str(workdir / compact_name(f)), out=str(workdir / name)
            )

    study("", SMALL_SETTING, {"hold_rule": "pressed"})
    # the force rule (added after the first rule's convergence check failed): a fragment is held by a bond as
    # strong as the hold force or a contact pressed that hard, so a bond's break no longer waits for the pair to
    # drift apart in the force-free band of Luding's law, where the relaxation's dynamics decide
    force = dict(small, hold_rule="force")
    plan["force_small"] = dict(force, out=str(workdir / "force_small"))
    plan["force_small_half_step"] = dict(force, **_halved("step"), out=str(workdir / "force_small_half_step"))
    plan["force_small_half_tol"] = dict(force, **_halved("tol"), out=str(workdir / "force_small_half_tol"))
    plan["force_small_quarter_step"] = dict(force, **quarter, out=str(workdir / "force_small_quarter_step"))
    # added after the force rule's half step moved the time by +11 % with the front 5-7 % behind at 1-3 s, before
    # anything broke: the same with the Table 5.6 power-law front, which does not depend on the packing's pores
    # (nor on the fragments carried away), to separate the model front's step dependence from the break-up's
    pl = dict(force, liquid_mode="power_law")
    plan["force_small_pl"] = dict(pl, out=str(workdir / "force_small_pl"))
    plan["force_small_pl_half_step"] = dict(pl, **_halved("step"), out=str(workdir / "force_small_pl_half_step"))
    plan["force_small_pl_half_tol"] = dict(pl, **_halved("tol"), out=str(workdir / "force_small_pl_half_tol"))
    # and the model front without break-up (model off) at the default and the half step, to the same 6.2 s: how
    # much of the half step's later front is the front's own step dependence on this 300-sphere tablet
    off = dict(BASE, wet_bonds=False, detach="none", stop="end_time", end_time=6.2, state=small["state"])
    plan["force_small_front_off"] = dict(off, out=str(workdir / "force_small_front_off"))
    plan["force_small_front_off_half_step"] = dict(
        off, **_halved("step"), out=str(workdir / "force_small_front_off_half_step")
    )
    # the static rule (added after the force rule's half step moved the time by +11 % and by +8 % with the power-law
    # front): intact bonds keep their dry law in the DEM and break where the relaxed packing's tension exceeds their
    # wet strength, so a break no longer follows the relaxation's transient overshoot after a radius jump
    static = dict(small, hold_rule="static")
    plan["static_small"] = dict(static, out=str(workdir / "static_small"))
    plan["static_small_half_step"] = dict(static, **_halved("step"), out=str(workdir / "static_small_half_step"))
    plan["static_small_half_tol"] = dict(static, **_halved("tol"), out=str(workdir / "static_small_half_tol"))
    # added after the static rule's half step (-5.4 %) and half tolerance (-9.4 %) missed the criterion: the same run
    # with a DEM step 2 % shorter and 2 % longer, the spread of the path itself on this 300-sphere tablet
    for dts in (0.44, 0.46):
        plan[f"static_small_dt_safety_{dts:g}"] = dict(
            static, dt_safety=dts, out=str(workdir / f"static_small_dt_safety_{dts:g}")
        )
    # the static rule's default, half step and half tolerance on further packings (REPLICATE_SEEDS: added after the
    # checks above were within the path's own spread)
    for seed in REPLICATE_SEEDS + MORE_SEEDS:
        rep = dict(static, state=str(workdir / small_compact_name(seed)))
        for variant, extra in (("", {}), ("_half_step", _halved("step")), ("_half_tol", _halved("tol"))):
            name = replicate_name(seed, variant)
            plan[name] = dict(rep, **extra, out=str(workdir / name))
    for seed in seeds_of_the_small_tablet():  # the quarter-tolerance diagnostic (QUARTER_TOL)
        name = replicate_name(seed, "_quarter_tol")
        plan[name] = dict(static, state=str(workdir / small_compact_name(seed)), **QUARTER_TOL, out=str(workdir / name))
    for seed in seeds_of_the_small_tablet():  # the check at half the tolerance (TIGHTER_CHECK)
        name = replicate_name(seed, TIGHTER_CHECK["half_step"])
        extra = dict(_halved("step"), **_halved("tol"))
        plan[name] = dict(static, state=str(workdir / small_compact_name(seed)), **extra, out=str(workdir / name))
    for seed in packings("fixed"):  # the half tolerance with the hold threshold fixed (FIXED_HOLD, FIXED_SEEDS)
        variants = (("", {}), ("_half_step", _halved("step"))) if seed in FIXED_SEEDS else ()
        for variant, extra in variants + ((FIXED_HOLD, _halved("tol_fixed")),):
            name = replicate_name(seed, variant)
            plan[name] = dict(static, state=str(workdir / small_compact_name(seed)), **extra, out=str(workdir / name))
    # the check on a larger tablet (LARGER_SEEDS; added after the sixteen packings left the half tolerance undecided)
    for seed in LARGER_SEEDS:
        base = dict(BASE, **SETTINGS[SMALL_SETTING], hold_rule="static", state=str(workdir / larger_compact_name(seed)))
        for variant, extra in LARGER_VARIANTS.items():
            name = larger_name(seed, variant)
            plan[name] = dict(base, **extra, out=str(workdir / name))
    # the study: the static rule's every setting (the force rule's convergence check failed before its study ran)
    for s in SETTINGS:
        study("static_", s, {"hold_rule": "static"})
    # the study again at half the tolerance (TIGHTER_CHECK), planned with that check, before its verdict; the
    # campaign runs these only once the check at that tolerance holds (:func:`tighter_study_wanted`)
    for s in SETTINGS:
        study(TIGHTER_PREFIX, s, {"hold_rule": "static", **_halved("tol")})
    # added after the quasi-static convergence check failed: the same small tablet in the thesis's real-time scheme,
    # where a bond breaks by the physical dynamics of the packing, not by the relaxation's (last: about an hour)
    plan["small_realtime"] = dict(small, scheme="realtime", hold_rule="force", out=str(workdir / "small_realtime"))
    return plan


def off_plan(workdir: Path, t_end: float, name: str = "small_off") -> dict:
    """The cost reference: the small tablet with the model off, to a model-on run's disintegration time."""
    return {
        name: dict(
            BASE,
            wet_bonds=False,
            detach="none",
            stop="end_time",
            end_time=round(t_end, 3),
            state=str(workdir / "compact_small"),
            out=str(workdir / name),
        )
    }


RULES = {"pressed": "", "force": "force_", "static": "static_"}
"""Hold rule -> prefix of its run names."""


def tighter_study_wanted(workdir: Path = WORKDIR) -> bool:
    """Whether the study at the tighter check's tolerance is to run: once that check holds over every packing."""
    return ensemble_converged(workdir, check="tighter") is True and ensemble_converged(workdir, "fixed") is not True


def _not_wanted(workdir: Path) -> set[str]:
    """Study runs not to run (nor to list as pending): the tighter study's until its check holds; once it holds,
    the static study's runs at the default tolerance that had not run (superseded)."""
    plan = disintegration_plan(workdir)
    tighter = {n for n in plan if n.startswith(TIGHTER_PREFIX)}
    if not tighter_study_wanted(workdir):
        return tighter
    return {f"static_{s}_{f}" for s in SETTINGS for f in FORMULATIONS}


def recorded_runs(workdir: Path = WORKDIR) -> set[str]:
    """The plan's runs not finished in ``workdir`` whose rows are in the committed tables (not re-run)."""
    plan = disintegration_plan(workdir)
    pending = set(table(workdir)[1]) | set(convergence(workdir)[1]) | set(replicates(workdir)[1])
    pending |= set(larger(workdir)[1])
    diag = diagnostics(workdir)
    kept = set(diag["run"]) if len(diag) else set()
    pending |= {n for n in DIAGNOSTICS if n not in kept}
    pending |= _not_wanted(workdir)
    return {n for n, p in plan.items() if finished(p) is None and n not in pending}


def run_all(workdir: Path = WORKDIR, only: str | None = None, threads: int = 1) -> list[str]:
    """Run the missing compactions and disintegrations one at a time; returns the runs still missing."""

    plan = disintegration_plan(workdir)
    recorded = recorded_runs(workdir)

    skip = _not_wanted(workdir)
    plan = {n: p for n, p in plan.items() if n not in skip or finished(p) is not None}

    def one(script, name, p):
        run_one("break_up", script, name, p, workdir, threads, only, recorded)

    needed = {Path(p["state"]).name for n, p in plan.items() if (only in n if only else n not in recorded)}
    for name, p in compaction_plan(workdir).items():
        if name in needed:
            one("compact.py", name, p)
    for name, p in list(plan.items()):
        one("disintegrate.py", name, p)
        if name in {f"{prefix}small" for prefix in RULES.values()} and finished(p) is not None:
            t = finished(p)["results"].get("disintegration_time_s")
            if t:
                ref = off_plan(workdir, t, f"{name}_off")
                plan.update(ref)
                one("disintegrate.py", f"{name}_off", ref[f"{name}_off"])
    return [n for n, p in plan.items() if finished(p) is None]


# --------------------------------------------------------------------------- tables

COLUMNS = [
    "hold_rule",
    "setting",
    "formulation",
    "wet_bond_factor",
    "wet_bond_time_s",
    "disintegration_time_s",
    "t_star_disintegration",
    "time_to_50pct_carried_away_s",
    "time_to_50pct_released_s",
    "largest_fragment_final_pct",
    "fragments_carried_away",
    "t_max_s",
    "t_star_max",
    "eps0_pct",
    "stop_reason",
    "dem_steps",
    "wall_s",
    "particles",
    "git_commit",
]


def _row(name: str, man: dict) -> dict:
    r, p = man["results"], man["parameters"]
    nan = math.nan
    return {
        "run": name,
        "hold_rule": p.get("hold_rule", "pressed"),
        "wet_bond_factor": p.get("wet_bond_factor"),
        "wet_bond_time_s": p.get("wet_bond_time"),
        "disintegration_time_s": r.get("disintegration_time_s") if r.get("disintegration_time_s") is not None else nan,
        "t_star_disintegration": r.get("t_star_disintegration") if r.get("t_star_disintegration") is not None else nan,
        "time_to_50pct_carried_away_s": r.get("time_to_50pct_carried_away_s")
        if r.get("time_to_50pct_carried_away_s") is not None
        else nan,
        "time_to_50pct_released_s": r.get("time_to_50pct_released_s")
        if r.get("time_to_50pct_released_s") is not None
        else nan,
        "largest_fragment_final_pct": 100 * r.get("largest_fragment_mass_fraction_final", nan),
        "fragments_carried_away": r.get("fragments_carried_away"),
        "t_max_s": r.get("t_max_s"),
        "t_star_max": r.get("t_star_max"),
        "eps0_pct": 100 * r.get("eps0", nan),
        "stop_reason": r.get("stop_reason"),
        "dem_steps": man.get("dem_steps"),
        "wall_s": round(float(man.get("wall_s", nan)), 1),
        "particles": int(sum(r.get("particles", {}).values())),
        "git_commit": man.get("git_commit"),
    }


def table(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The study table (setting x formulation) from the finished runs or, where a run's folder is gone, the
    ``record`` (default: the committed table), and the names still pending."""
    record = record or Record(CSV, ("setting", "formulation"), measured="dem_steps")
    rows, pending = [], []
    skip = _not_wanted(workdir)
    for name, p in disintegration_plan(workdir).items():
        if "small" in name or "_larger_" in name or (name in skip and finished(p) is None):
            continue
        setting, form = name.split("_PH101", 1)
        man = finished(p)
        if man is None:
            kept = record.get((setting, "PH101" + form))
            if not kept:
                pending.append(name)
            rows += [dict(r, run=name) for r in kept]
            continue
        rows.append(dict(_row(name, man), setting=setting, formulation="PH101" + form))
    df = pd.DataFrame(rows, columns=COLUMNS + ["run"])
    return df[COLUMNS], pending


CONVERGENCE_RUNS = (
    "small",
    "small_realtime",
    "small_half_step",
    "small_half_tol",
    "small_quarter_step",
    "small_dt_safety_0.44",
    "small_dt_safety_0.46",
    "small_growth",
    "small_growth_half_step",
)


def convergence(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The small tablet under each hold rule: default, half step, half tolerance (and the other variants), and the
    model off to the same time; each rule's runs against its own default (rows of runs whose folders are gone
    from ``record``, default the committed table)."""
    record = record or Record(CONVERGENCE_CSV, "run", measured="dem_steps")
    plan = disintegration_plan(workdir)
    rows, pending = [], []
    for rule, prefix in RULES.items():
        names = [prefix + n for n in CONVERGENCE_RUNS if prefix + n in plan]
        small = finished(plan[prefix + "small"])
        if small is not None and small["results"].get("disintegration_time_s"):
            plan.update(off_plan(workdir, small["results"]["disintegration_time_s"], f"{prefix}small_off"))
        names.append(f"{prefix}small_off")
        ref = math.nan
        for name in names:
            p = plan.get(name)
            man = finished(p) if p else None
            if man is None:
                kept = record.get(name)
                if not kept:
                    pending.append(name)
                    continue
                row = kept[0]
                if name == prefix + "small":
                    ref = row["disintegration_time_s"]
                row["disintegration_time_vs_default_pct"] = 100 * (row["disintegration_time_s"] / ref - 1)
                rows.append(row)
                continue
            ts = pd.read_csv(Path(p["out"]) / "timeseries.csv")
            t_end = float(ts["time_s"].iloc[-1])
            row = _row(name, man)
            phases = man["results"].get("wall_by_phase_s", {})
            row.update(
                hold_rule=rule,
                bond_wall_s=phases.get("bonds", 0.0) + phases.get("detach", 0.0),
                t_end_s=t_end,
                dem_steps_per_s=man["dem_steps"] / t_end if t_end > 0 else math.nan,
                wall_s_per_s=float(man["wall_s"]) / t_end if t_end > 0 else math.nan,
            )
            if name == prefix + "small":
                ref = row["disintegration_time_s"]
            row["disintegration_time_vs_default_pct"] = 100 * (row["disintegration_time_s"] / ref - 1)
            rows.append(row)
    return pd.DataFrame(rows), pending


DIAGNOSTICS = (
    "force_small",
    "force_small_half_step",
    "force_small_quarter_step",
    "force_small_pl",
    "force_small_pl_half_step",
    "force_small_pl_half_tol",
    "force_small_front_off",
    "force_small_front_off_half_step",
)
"""The small tablet's runs that separate the model front's step dependence from the break-up's (added after the
force rule's half step): the power-law front, and the model front with the model off."""
FRONT_TIMES = (1.0, 2.0, 3.0, 4.0)


def diagnostics(workdir: Path = WORKDIR, record: Record | None = None) -> pd.DataFrame:
    """Per finished diagnostic run (or recorded one, ``record``, default the committed table): front,
    disintegration time against its default, and the front depth and wetted-zone porosity at :data:`FRONT_TIMES`."""
    record = record or Record(DIAGNOSTICS_CSV, "run", measured="front")
    plan, rows = disintegration_plan(workdir), []
    for name in DIAGNOSTICS:
        man = finished(plan[name])
        if man is None:
            for r in record.get(name):
                rows.append({k: v for k, v in r.items() if k != "disintegration_time_vs_default_pct"})
            continue
        ts = pd.read_csv(Path(plan[name]["out"]) / "timeseries.csv")
        t = ts["time_s"].to_numpy()
        row = {
            "run": name,
            "front": man["parameters"]["liquid_mode"],
            "wet_bonds": bool(man["parameters"].get("wet_bonds")),
            "disintegration_time_s": man["results"].get("disintegration_time_s") or math.nan,
        }
        for x in FRONT_TIMES:
            inside = x <= t[-1]
            row[f"front_um_at_{x:g}s"] = (
                round(1e6 * float(np.interp(x, t, ts["front_depth_m"])), 1) if inside else math.nan
            )
            row[f"eps_wetted_at_{x:g}s"] = round(float(np.interp(x, t, ts["eps_wetted"])), 3) if inside else math.nan
        rows.append(row)
    df = pd.DataFrame(rows)
    if len(df):
        ref = {"model": "force_small", "power_law": "force_small_pl"}
        by = df.set_index("run")["disintegration_time_s"]
        df["disintegration_time_vs_default_pct"] = [
            100 * (r.disintegration_time_s / by[ref[r.front]] - 1) if ref.get(r.front) in by.index else math.nan
            for r in df.itertuples()
        ]
    return df


def diagnostics_text(diag: pd.DataFrame) -> list[str]:
    """What the diagnostic runs show, computed from them (empty until the pairs it compares have finished)."""
    by = diag.set_index("run")
    out = []
    d = by["disintegration_time_vs_default_pct"]
    pl = [r for r in ("force_small_pl_half_step", "force_small_pl_half_tol") if r in d.index and np.isfinite(d[r])]
    if len(pl) == 2:
        ok = all(abs(d[r]) <= 5.0 for r in pl)
        out.append(
            "With the power-law front the convergence check "
            + ("holds" if ok else "does not hold")
            + f" (half step {d['force_small_pl_half_step']:+.1f} %, "
            + f"half tolerance {d['force_small_pl_half_tol']:+.1f} %)"
            + (
                ": the break-up itself converges in the macro step; what moves the model-front runs is the front."
                if ok
                else ": the break-up's own step dependence, not only the front's."
            )
        )
    if {"force_small", "force_small_front_off"} <= set(by.index):
        a, b = by.loc["force_small"], by.loc["force_small_front_off"]
        out.append(
            f"The break-up speeds the model front up: at 3 s it is {a['front_um_at_3s']:.0f} um deep with the model "
            f"(wetted-zone porosity {a['eps_wetted_at_3s']:.3f}) against {b['front_um_at_3s']:.0f} um without it "
            f"({b['eps_wetted_at_3s']:.3f}): the pores left by the fragments carried away raise Eq. 6.3's porosity "
            "ahead of the front, so the front and the break-up feed each other."
        )
    if {"force_small_front_off", "force_small_front_off_half_step"} <= set(by.index):
        a, b = by.loc["force_small_front_off"], by.loc["force_small_front_off_half_step"]
        out.append(
            "Without break-up the model front moves with the step by "
            f"{100 * (b['front_um_at_3s'] / a['front_um_at_3s'] - 1):+.1f} % "
            f"at 3 s ({a['front_um_at_3s']:.0f} against {b['front_um_at_3s']:.0f} um)."
        )
    return [" ".join(out), ""] if out else []


RESOLVED = 0.05
"""Two disintegration times are ordered only if the later is more than this fraction later: the 5 % of the
convergence check, within which a time is not the model's (issue 22's criterion, fixed before the study)."""


def _later(a: float, b: float) -> bool:
    """Whether ``b`` is resolved later than ``a`` (:data:`RESOLVED`; never-disintegrated is ``inf``)."""
    return b > a * (1 + RESOLVED)


def _ordered(names, t) -> str:
    """The formulations from the fastest, ``<`` between resolved neighbours and ``~`` between times within
    :data:`RESOLVED` of each other (never-disintegrated ones last, unordered among themselves)."""
    done = sorted((x, n) for n, x in ((n, t[n]) for n in names) if np.isfinite(x))
    out = ""
    for k, (x, n) in enumerate(done):
        out += ("" if not k else " < " if _later(done[k - 1][0], x) else " ~ ") + f"{n} {x:.1f} s"
    never = [n for n in names if not np.isfinite(t[n])]
    if never:
        out += ("; " if out else "") + f"never (by {END_TIME:g} s): {', '.join(never)}"
    return out


MINIMUM, POROSITY_ORDER, NONE = "a minimum at 5 %, as the literature", "faster with more porosity", "none disintegrated"
SERIES = {
    "CCS 2/5/8 %": ("PH101_CCS2", "PH101_CCS5", "PH101_CCS8"),
    "PH101 at 22/15/10 % porosity": ("PH101_e22", "PH101_e15", "PH101_e10"),
}
"""The two series the literature says something of (section 6.4), by label."""


def series_verdict(label: str, t: dict) -> str:
    """What one series' disintegration times ``t`` (formulation -> s, NaN: never) say against the literature, times
    within :data:`RESOLVED` of each other not ordered."""
    a, b, c = (t[n] if np.isfinite(t[n]) else math.inf for n in SERIES[label])
    if not any(np.isfinite([a, b, c])):
        return NONE
    if label.startswith("CCS"):
        if _later(b, a) and _later(b, c):
            return MINIMUM
        if _later(a, b) or _later(c, b):
            return "no minimum at 5 %"
        return "no minimum at 5 % resolved (5 % within 5 % of a neighbour)"
    return POROSITY_ORDER if _later(a, b) and _later(b, c) else "not resolved in the order of the porosity"


def _series(df: pd.DataFrame):
    """(setting, label, times) for every setting's series whose formulations have all finished."""
    for setting, g in df.groupby("setting", sort=False):
        t = dict(zip(g["formulation"], g["disintegration_time_s"].astype(float)))
        for label, names in SERIES.items():
            if all(n in t for n in names):
                yield setting, label, t


def trend_text(df: pd.DataFrame) -> list[str]:
    """Per setting, what the literature the thesis cites says against what the runs give (only where every
    formulation of a series has finished), with times within :data:`RESOLVED` of each other not ordered: the CCS
    series' minimum at 5 %, and faster with more porosity."""
    return [
        f"- `{setting}`, {label}: {_ordered(SERIES[label], t)}: {series_verdict(label, t)}."
        for setting, label, t in _series(df)
    ]


def trend_summary(df: pd.DataFrame, rule: str = "static") -> list[str]:
    """Over ``rule``'s settings whose two series have finished: in how many the CCS minimum at 5 % and the
    porosity order come out (:func:`series_verdict`), and in how many no tablet disintegrated."""
    verdicts: dict = {}
    for setting, label, t in _series(df[df["hold_rule"] == rule]):
        verdicts.setdefault(setting, {})[label] = series_verdict(label, t)
    settings = [s for s, v in verdicts.items() if len(v) == len(SERIES)]
    if not settings:
        return []
    n = len(settings)
    count = {x: sum(x in verdicts[s].values() for s in settings) for x in (MINIMUM, POROSITY_ORDER)}
    none = sum(all(v == NONE for v in verdicts[s].values()) for s in settings)
    return [
        f"Over the {n} settings of the `{rule}` rule (the converged one): the literature's CCS minimum at 5 % comes "
        f"out in {count[MINIMUM]} of {n}, faster with more porosity in {count[POROSITY_ORDER]} of {n}, and in {none} "
        f"of {n} no tablet disintegrated by {END_TIME:g} s. What disintegrates when is set by the assumed wet factor "
        "and time constant; the model does not predict it without them.",
        "",
    ]


def _rule_text(conv: pd.DataFrame, rule: str) -> list[str]:
    """One hold rule's convergence verdict and cost, from its small-tablet runs."""
    prefix = RULES[rule]
    g = conv[conv["hold_rule"] == rule] if len(conv) else conv
    if not len(g):
        return []
    by = g.set_index("run")
    d = by["disintegration_time_vs_default_pct"]
    moved = [
        f"`{r}` {d[r]:+.1f} %"
        for r in by.index
        if r not in (prefix + "small", prefix + "small_off") and np.isfinite(d[r])
    ]
    lines = []
    if moved:
        lines.append(
            f"Hold rule `{rule}`, disintegration time against its default "
            f"({by.loc[prefix + 'small', 'disintegration_time_s']:.2f} s): "
            + ", ".join(moved)
            + " (criterion: within 5 %)."
            + (
                " The quarter-step, shorter-DEM-step and growth runs were added after the half-step run had missed "
                "the criterion."
                if rule == "pressed"
                else ""
            )
        )
    checks = [prefix + r for r in ("small_half_step", "small_half_tol")]
    if all(r in d and np.isfinite(d[r]) for r in checks):
        bad = [r for r in checks if abs(d[r]) > 5.0]
        q = prefix + "small_quarter_step"
        lines.append(
            (
                "The convergence check holds: half step and half tolerance within 5 %."
                if not bad
                else f"The convergence check does not hold ({', '.join(f'`{r}` {d[r]:+.1f} %' for r in bad)})."
            )
            + (
                f" Smaller steps move it further (`{q}` {d[q]:+.1f} %): the disintegration time is set by the macro "
                "step, not converged."
                if bad and q in d and np.isfinite(d[q]) and abs(d[q]) > abs(d[prefix + "small_half_step"])
                else ""
            )
        )
    noise = [prefix + f"small_dt_safety_{v}" for v in ("0.44", "0.46")]
    noise = [r for r in noise if r in d.index and np.isfinite(d[r])]
    if noise and all(r in d and np.isfinite(d[r]) for r in checks):
        spread = max(abs(d[r]) for r in noise)
        worst = max(abs(d[r]) for r in checks)
        lines.append(
            f"A 2 % change of the DEM step, which is no convergence parameter, moved it by up to {spread:.1f} % "
            f"({', '.join(f'`{r}` {d[r]:+.1f} %' for r in noise)}): the path's own spread on this tablet"
            + (" (these runs were added after the check had failed). " if rule == "static" else ". ")
            + (
                "The check's misses are within it: on a tablet this small the 5 % criterion cannot tell "
                "convergence from the spread; a larger tablet or replicates would."
                if worst <= spread
                else f"The check's largest miss ({worst:.1f} %) is beyond it."
            )
        )
    off = prefix + "small_off"
    if off in by.index and prefix + "small" in by.index:
        on, ref = by.loc[prefix + "small"], by.loc[off]
        lines.append(
            f"Cost of the model per physical second (to the same {on['t_end_s']:.2f} s): "
            f"{on['dem_steps_per_s'] / ref['dem_steps_per_s']:.2f}x the DEM steps and "
            f"{on['wall_s_per_s'] / ref['wall_s_per_s']:.2f}x the wall time of the model off; weakening the bonds "
            f"and finding the fragments took {100 * on['bond_wall_s'] / on['wall_s']:.1f} % of the wall time."
        )
    return lines + [""] if lines else []


def convergence_text(conv: pd.DataFrame) -> list[str]:
    """The 5 % criterion on the disintegration time and the cost, per hold rule."""
    if "disintegration_time_vs_default_pct" not in conv:
        return []
    return [line for rule in RULES for line in _rule_text(conv, rule)]


def converged(conv: pd.DataFrame, rule: str):
    """Whether ``rule``'s half step and half tolerance are both within 5 % (None: not both finished)."""
    if not len(conv) or "run" not in conv:
        return None
    d = conv.set_index("run")["disintegration_time_vs_default_pct"]
    checks = [RULES[rule] + r for r in ("small_half_step", "small_half_tol")]
    if not all(r in d and np.isfinite(d[r]) for r in checks):
        return None
    return all(abs(d[r]) <= 5.0 for r in checks)


REPLICATES_CSV = SECTIONS / "break_up_replicates.csv"
VARIANTS = {"half_step": "_half_step", "half_tol": "_half_tol"}


def replicates(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The static rule's convergence runs per fill seed of the small tablet (:func:`seeds_of_the_small_tablet`):
    each seed's default disintegration time and each variant's (:data:`VARIANT_RUNS`) change against it [%];
    a run whose folder is gone is taken from ``record`` (default: the committed table)."""
    record = record or Record(REPLICATES_CSV, "seed")
    plan, rows, pending = disintegration_plan(workdir), [], []
    for seed in packings("fixed"):
        row = {"seed": seed}
        names = {"default": replicate_name(seed)} | {v: replicate_name(seed, s) for v, s in VARIANT_RUNS.items()}
        times = {}
        for v, name in names.items():
            if name not in plan:  # a variant this packing does not have (FIXED_SEEDS)
                times[v] = row[f"{v}_disintegration_time_s"] = math.nan
                continue
            man = finished(plan[name])
            t = (man["results"].get("disintegration_time_s") if man else None) or math.nan
            if man is None:
                kept = (record.rows.get(seed) or [{}])[0].get(f"{v}_disintegration_time_s")
                if kept is not None and np.isfinite(kept):
                    record.get(seed)
                    t = float(kept)
                else:
                    pending.append(name)
            times[v] = t
            row[f"{v}_disintegration_time_s"] = t
        for v in VARIANT_RUNS:
            row[f"{v}_vs_default_pct"] = 100 * (times[v] / times["default"] - 1)
        for check, runs in CHECKS.items():
            if check != "tied":  # the tied check is the *_vs_default_pct columns
                base = times[_variant(runs.get("default", ""))]
                for v in VARIANTS:
                    row[_check_column(check).format(v)] = 100 * (times[_variant(runs[v])] / base - 1)
        rows.append(row)
    return pd.DataFrame(rows), pending


def larger(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The check on the larger tablet (:data:`LARGER_SEEDS`): per packing its default disintegration time, the half
    step's and the half tolerance's, and their changes against it [%]; a run whose folder is gone is taken from
    ``record`` (default: the committed table), the rest is pending."""
    record = record or Record(LARGER_CSV, "seed")
    plan, rows, pending = disintegration_plan(workdir), [], []
    for seed in LARGER_SEEDS:
        row, kept = {"seed": seed, "particles": math.nan}, (record.rows.get(seed) or [{}])[0]
        for variant in LARGER_VARIANTS:
            col = f"{variant.lstrip('_') or 'default'}_disintegration_time_s"
            man = finished(plan[larger_name(seed, variant)])
            t = (man["results"].get("disintegration_time_s") if man else None) or math.nan
            steps = col.replace("disintegration_time_s", "dem_steps")
            if man is not None:
                row["particles"] = int(sum(man["results"].get("particles", {}).values()))
                row[steps], row["git_commit"] = man.get("dem_steps"), man.get("git_commit")
            elif kept.get(col) is not None and np.isfinite(kept[col]):
                record.get(seed)
                t, row["particles"], row[steps] = float(kept[col]), kept.get("particles"), kept.get(steps)
                row["git_commit"] = kept.get("git_commit")
            else:
                pending.append(larger_name(seed, variant))
            row[col] = t
        for v in VARIANTS:
            row[f"{v}_vs_default_pct"] = 100 * (
                row[f"{v}_disintegration_time_s"] / row["default_disintegration_time_s"] - 1
            )
        rows.append(row)
    cols = ["seed", "particles"] + [f"{v}_disintegration_time_s" for v in ("default", *VARIANTS)]
    cols += [f"{v}_vs_default_pct" for v in VARIANTS] + [f"{v}_dem_steps" for v in ("default", *VARIANTS)]
    df = pd.DataFrame(rows)
    return df[[c for c in cols + ["git_commit"] if c in df]], pending


def larger_text(df: pd.DataFrame, pending: list[str]) -> list[str]:
    """The larger tablet's verdict per variant once every packing has run (the criterion of
    :func:`replicate_verdict`), and what is pending."""
    if pending:
        return [f"Pending: {', '.join(pending)}.", ""]
    return [f"Over all {len(df)} packings: {larger_summary(df)}.", ""]


def larger_summary(df: pd.DataFrame) -> str:
    """Each variant's mean change on the larger tablet, its standard error, verdict, bound and how many moved later."""
    parts = []
    for v in VARIANTS:
        x = df[f"{v}_vs_default_pct"]
        verdict, mean, se = replicate_verdict(x)
        parts.append(
            f"{v.replace('_', ' ')} {mean:+.1f} +- {se:.1f} % (**{verdict}**; bound {abs(mean) + 2 * se:.1f} %, "
            f"{int((x > 0).sum())} of {len(x)} later)"
        )
    return "; ".join(parts)


def larger_converged(larger_table: tuple[pd.DataFrame, list[str]]):
    """Whether the larger tablet's check holds for both variants (True), fails or is undecided (False); None while
    its runs are pending."""
    df, pending = larger_table
    if pending or not len(df):
        return None
    return all(replicate_verdict(df[f"{v}_vs_default_pct"])[0] == "holds" for v in VARIANTS)


def _variant(suffix: str) -> str:
    return {s: v for v, s in VARIANT_RUNS.items()}[suffix] if suffix else "default"


def _check_column(check: str) -> str:
    """The replicates table's column (``.format(variant)``) of a check's change against its own default [%]."""
    return "{}_vs_default_pct" if check == "tied" else check + "_{}_vs_its_default_pct"


def replicate_verdict(changes, limit: float = 5.0) -> tuple[str, float, float]:
    """The ensemble criterion of :data:`REPLICATE_SEEDS` on one variant's per-seed changes [%]: ("holds" | "fails"
    | "undecided", mean, standard error of the mean).  Holds if the mean is within ``limit`` and two standard
    errors from it, fails if the mean is beyond it, undecided otherwise (or with fewer than two seeds)."""
    x = np.asarray([c for c in changes if np.isfinite(c)], dtype=float)
    if len(x) < 2:
        return "undecided", float(x.mean()) if len(x) else math.nan, math.nan
    mean, se = float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x)))
    if abs(mean) > limit:
        return "fails", mean, se
    return ("holds" if abs(mean) + 2 * se <= limit else "undecided"), mean, se


def replicates_text(rep: pd.DataFrame, pending: list[str]) -> list[str]:
    """The ensemble verdict per variant over the first four packings (as fixed) and over every finished one, and
    the quarter-tolerance diagnostic; what is pending."""
    out = []
    first = rep[rep["seed"].isin((SMALL["seed"],) + REPLICATE_SEEDS)]
    full = rep
    rep = rep[rep["seed"].isin(packings("tied"))]
    for label, sub in (("the first four packings", first), (f"all {len(rep)} packings", rep)):
        if label != "the first four packings" and len(sub) == len(first):
            continue
        done = sub.dropna(subset=[f"{v}_vs_default_pct" for v in VARIANTS])
        if len(done) < len(sub):
            continue
        out.append(f"Over {label}: " + _verdicts(done, "default_disintegration_time_s", "{}_vs_default_pct"))
    intro = {
        "tighter": f"The same check at half the tolerance ({DEFAULTS['relax_tol'] / 2:g}; chosen after seeing the "
        "check above, so said to be so)",
        "fixed": "With the hold threshold fixed at its default (`hold_force_fraction` "
        f"{DEFAULTS['hold_force_fraction']:g} of the mean contact force; chosen after seeing the two checks above, "
        "so said to be so)",
    }
    for check, text in intro.items():
        mine = full[full["seed"].isin(packings(check))]
        done = mine.dropna(subset=[_check_column(check).format(v) for v in VARIANTS])
        if len(done) == len(mine) and len(mine):
            default = _variant(CHECKS[check].get("default", "")) + "_disintegration_time_s"
            out.append(f"{text} over all {len(done)} packings: " + _verdicts(done, default, _check_column(check)))
    q = rep["quarter_tol_vs_default_pct"].dropna()
    h = rep.loc[q.index, "half_tol_vs_default_pct"]
    if len(q) == len(rep):
        se = q.std(ddof=1) / math.sqrt(len(q))
        out.append(
            f"Quarter tolerance (diagnostic): {q.mean():+.1f} % +- {se:.1f} % against the default, against "
            f"{h.mean():+.1f} % at half tolerance on the same packings (a further {q.mean() - h.mean():+.1f} % "
            "from half to quarter)."
        )
    out.append(
        "Criterion, fixed before the runs: the mean within 5 % and two standard errors from it; undecided if the mean "
        "is within 5 % but not two standard errors from it."
    )
    lines = [" ".join(out), ""]
    if pending:
        lines += [f"Pending: {', '.join(pending)}.", ""]
    return lines


def _fixed_summary(rep: pd.DataFrame) -> str:
    """The check with the threshold fixed in a clause: each variant's mean change and verdict, and the half
    tolerance's bound at two standard errors and how many packings moved later."""
    rep = rep[rep["seed"].isin(packings("fixed"))]
    parts = []
    for v in VARIANTS:
        x = rep[_check_column("fixed").format(v)]
        verdict, mean, se = replicate_verdict(x)
        later = int((x > 0).sum())
        parts.append(
            f"{v.replace('_', ' ')} {mean:+.1f} +- {se:.1f} % ({verdict}; bound {abs(mean) + 2 * se:.1f} %, "
            f"{later} of {len(x)} later)"
        )
    return "; ".join(parts)


def _verdicts(done: pd.DataFrame, default_col: str, change_col: str) -> str:
    """The default's mean time and spread over the packings of ``done``, and each variant's ensemble verdict."""
    parts = []
    for v in VARIANTS:
        verdict, mean, se = replicate_verdict(done[change_col.format(v)])
        parts.append(f"{v.replace('_', ' ')} {mean:+.1f} % +- {se:.1f} % (standard error): **{verdict}**")
    t = done[default_col]
    return (
        f"the default's disintegration time is {t.mean():.2f} s (standard deviation {t.std(ddof=1):.2f} s between "
        "packings); mean change against each packing's own default: " + "; ".join(parts) + "."
    )


def ensemble_converged(workdir: Path = WORKDIR, check: str = "tied", replicated=None):
    """Whether the static rule's ensemble check (:data:`CHECKS`) holds over its packings (:func:`packings`, True)
    or fails or is undecided (False); None while its runs are pending.  ``replicated``: :func:`replicates`'s
    answer if already at hand."""
    rep, pending = replicated or replicates(workdir)
    runs = [replicate_name(s, x) for s in packings(check) for x in ("", *CHECKS[check].values())]
    if any(n in pending for n in runs) or not len(rep):
        return None
    rep = rep[rep["seed"].isin(packings(check))]
    return all(replicate_verdict(rep[_check_column(check).format(v)])[0] == "holds" for v in VARIANTS)


RULE_TEXT = {
    "pressed": '`hold_rule = "pressed"`, the first rule: a bond holds while it has any adhesion, a contact while '
    "its overlap exceeds its plastic overlap",
    "force": '`hold_rule = "force"`: a bond holds while its Luding tensile strength is at least the hold force, '
    "a contact while it carries that much in compression; the DEM uses the weakened adhesion",
    "static": '`hold_rule = "static"`: intact bonds keep their dry law in the DEM and break where the relaxed '
    "packing pulls on them harder than their wet strength",
}


def lead_text(
    conv: pd.DataFrame, checks: dict | None = None, fixed_summary: str = "", larger_summary: str = ""
) -> list[str]:
    """What the model can and cannot rank, from the small tablet's convergence runs (empty until they ran);
    ``checks`` (check -> :func:`ensemble_converged`, and ``"larger"`` -> :func:`larger_converged`) decide the static
    rule once its packings have run; the larger tablet's verdict, once it has one, comes first."""
    n = len(seeds_of_the_small_tablet())
    checks = checks or {}
    out = []
    for rule, text in RULE_TEXT.items():
        ok = converged(conv, rule)
        if ok is None:
            continue
        if rule == "static" and checks.get("larger") is not None:
            tablet = (
                f"the larger tablet ({LARGER_FORMULATION}, {SCALE:g} scale, {len(LARGER_SEEDS)} packings; planned "
                "after the 300-sphere tablet's check)"
            )
            small = (
                f" On the 300-sphere tablet ({len(packings('fixed'))} packings): {fixed_summary}."
                if fixed_summary
                else ""
            )
            if checks["larger"]:
                verdict = (
                    f"**the convergence check holds on {tablet}**: {larger_summary}.{small} Differences between "
                    "formulations larger than 5 % are the model's, under the assumed wet factor, time constant and "
                    "hold threshold; closer ones are not."
                )
            else:
                verdict = (
                    f"**not shown converged on {tablet}** either: {larger_summary}.{small} Its times carry that much "
                    "from the relaxation alone: a difference between formulations several times larger is the "
                    "model's (under the assumed wet factor, time constant and hold threshold), a smaller one is not."
                )
        elif rule == "static" and checks.get("fixed") is not None:
            nf = len(packings("fixed"))
            if checks["fixed"]:
                verdict = (
                    f"**the convergence check holds over {nf} packings** with the hold threshold fixed "
                    "(`hold_force_fraction`, assumed; below): differences between formulations larger than 5 % are "
                    "the model's, under the assumed wet factor, time constant and hold threshold."
                )
            else:
                verdict = (
                    f"**not shown converged over {nf} packings** with the hold threshold fixed: "
                    + (fixed_summary or "see below")
                    + ". Its times carry that much from the relaxation alone: a difference between formulations "
                    "several times larger is the model's (under the assumed wet factor, time constant and hold "
                    "threshold), a smaller one is not."
                )
        elif rule == "static" and checks.get("tied") is not None:
            verdict = (
                f"**the convergence check holds over {n} packings** of the small tablet (the mean change of half "
                "step and half tolerance within 5 %, two standard errors from it)."
                if checks["tied"]
                else f"**not shown converged over {n} packings** (below); with the hold threshold fixed: pending."
            )
        elif ok:
            verdict = (
                "**the convergence check holds** on the small tablet (half step and half tolerance within 5 %): "
                "differences between formulations larger than that are the model's, under the assumed wet factor "
                "and time constant."
            )
        elif rule == "static":
            verdict = (
                "**not converged on one packing**, by misses comparable to that packing's own spread (below); "
                "further packings decide (pending until their runs finish)."
            )
        else:
            verdict = "**not converged in the macro step**: its times are not predictions."
        out.append(f"**{rule}** ({text}): " + verdict)
    if converged(conv, "pressed") is False:
        out.append(
            "Our reading, not proven: with the first two rules a weakened bond broke when the relaxation's "
            "transient after each radius jump pulled the pair apart, so smaller steps broke fewer bonds (the "
            "power-law front, below, moves with the step too, so the front is not the cause); the static rule "
            "breaks bonds on relaxed packings only: its time no longer moves with the step, but a more precise "
            "relaxation delays it (below)."
        )
    return [" ".join(out), ""] if out else []


def ranking_text(df: pd.DataFrame) -> list[str]:
    """One line per setting: the formulations from the fastest to disintegrate to the slowest, ``~`` where two
    neighbours are within :data:`RESOLVED` of each other (not ranked)."""
    lines = []
    for setting, g in df.groupby("setting", sort=False):
        t = dict(zip(g["formulation"], g["disintegration_time_s"].astype(float)))
        lines.append(f"- `{setting}`: " + _ordered(list(t), t))
    return lines


def section(workdir: Path = WORKDIR) -> str:
    records = {
        "study": Record(CSV, ("setting", "formulation"), measured="dem_steps"),
        "convergence": Record(CONVERGENCE_CSV, "run", measured="dem_steps"),
        "replicates": Record(REPLICATES_CSV, "seed"),
        "diagnostics": Record(DIAGNOSTICS_CSV, "run", measured="front"),
        "larger": Record(LARGER_CSV, "seed"),
    }
    df, pending = table(workdir, records["study"])
    conv, conv_pending = convergence(workdir, records["convergence"])
    replicated = replicates(workdir, records["replicates"])
    checks = {c: ensemble_converged(workdir, c, replicated) for c in CHECKS}
    fixed_summary = _fixed_summary(replicated[0]) if checks["fixed"] is not None else ""
    bigger = larger(workdir, records["larger"])
    checks["larger"] = larger_converged(bigger)
    write_csv(CSV, df)
    write_csv(CONVERGENCE_CSV, conv)
    lines = [
        "## Break-up: the wet-bond model (issue 22)",
        "",
        "`make validate-break-up` (`campaigns/break_up.py`); opt-in model `wet_bonds = 1` "
        "(`disintegration/bonds.py`, parameters in `disintegration/config.py`). The wet factor and its time "
        "constant are **assumed** (the thesis measured no wet bond strength); the settings were fixed before any "
        f"run, none per formulation. Tablets: {SCALE:g} scale, seed {SEED}, thesis Luding set, model front with "
        f"Table 6.4 z, each run to its disintegration (largest fragment below 10 % of the dry mass) or "
        f"{END_TIME:g} s. Table: `docs/validation/break_up.csv`.",
        "",
    ] + lead_text(conv, checks, fixed_summary, larger_summary(bigger[0]) if checks["larger"] is not None else "")
    lines += records["study"].text("study rows")
    if len(df):
        show = df.drop(columns=["git_commit", "wet_bond_factor", "wet_bond_time_s"])
        lines += (
            [
                md_table(show),
                "",
                f"Ranking by disintegration time (fastest first; `~`: within {100 * RESOLVED:g} % of each other, "
                "not ranked):",
                "",
            ]
            + ranking_text(df)
            + [""]
        )
        trends = trend_text(df)
        if trends:
            lines += ["Against what the thesis cites (section 6.4):", ""] + trends + [""] + trend_summary(df)
    else:
        lines += ["No study run has finished yet.", ""]
    if pending:
        lines += [
            f"Pending (not finished when this section was written; the same command resumes them): "
            f"{', '.join(pending)}.",
            "",
        ]
    lines += [
        "### Convergence and cost (small tablet)",
        "",
        f"{sum(SMALL['n_particles'].values())} spheres of {SMALL['formulation']} in a "
        f"{SMALL['die_radius'] * 1e3:g} mm die, setting `{SMALL_SETTING}`, under each hold rule: the default, every "
        "macro-step bound halved, the relaxation tolerance halved (criterion: the disintegration time within 5 %), "
        "and the model off to the same physical time (the cost per physical second). "
        "Table: `docs/validation/break_up_convergence.csv`.",
        "",
    ]
    if len(conv):
        cols = [
            c
            for c in (
                "run",
                "hold_rule",
                "disintegration_time_s",
                "disintegration_time_vs_default_pct",
                "largest_fragment_final_pct",
                "t_end_s",
                "dem_steps",
                "dem_steps_per_s",
                "wall_s",
                "wall_s_per_s",
            )
            if c in conv
        ]
        lines += [md_table(conv[cols]), ""] + records["convergence"].text("runs") + convergence_text(conv)
    if conv_pending:
        lines += [f"Pending: {', '.join(conv_pending)}.", ""]
    rep, rep_pending = replicated
    write_csv(REPLICATES_CSV, rep)
    intro = (
        f"Added after the static rule's check on seed {SMALL['seed']} missed by amounts comparable to the path's "
        f"own spread: the same tablet filled with seeds {', '.join(map(str, REPLICATE_SEEDS))} (fixed before their "
        "runs), each with its default, half step and half tolerance; changes are against each packing's own "
        f"default. Seeds {', '.join(map(str, MORE_SEEDS))} were added after the first four left the half tolerance "
        "undecided, the quarter tolerance on every packing after the half tolerance had moved three of them by +5 "
        "to +6 %, and the check at half the tolerance (`tighter_` columns: the half-tolerance run as the default, "
        "the quarter tolerance and a half step at half tolerance as its variants) after all eight had left the half "
        "tolerance undecided; then the half tolerance with the hold threshold fixed (`fixed_` columns, "
        "`hold_force_fraction`) on every packing, after each halving of the tolerance had moved the time on, and "
        f"seeds {FIXED_SEEDS[0]}-{FIXED_SEEDS[-1]} for that check alone (default, half step, fixed half tolerance) "
        "after three of its first eight packings had finished. Table: `docs/validation/break_up_replicates.csv`."
    )
    lines += ["### The static rule over further packings of the small tablet", "", intro, "", md_table(rep), ""]
    lines += records["replicates"].text("packings' rows (in part)") + replicates_text(rep, rep_pending)
    write_csv(LARGER_CSV, bigger[0])
    lines += [
        "### The static rule on a larger tablet",
        "",
        f"Added after the sixteen packings of the 300-sphere tablet had left the half tolerance undecided: the study's "
        f"{LARGER_FORMULATION} tablet ({SCALE:g} scale) filled with seeds {', '.join(map(str, LARGER_SEEDS))}, "
        f"setting `{SMALL_SETTING}`, each with its default, every macro-step bound halved and the relaxation "
        "tolerance halved (the hold threshold fixed); changes against each packing's own default, the same "
        "criterion. Formulation, packings and criterion were fixed before any of its runs, and none are added after "
        f"its verdict. Seed {SEED}'s default has the study's parameters. Table: `docs/validation/break_up_larger.csv`.",
        "",
        md_table(bigger[0]),
        "",
    ]
    lines += records["larger"].text("packings' rows (in part)") + larger_text(*bigger)
    diag = diagnostics(workdir, records["diagnostics"])
    if len(diag):
        write_csv(DIAGNOSTICS_CSV, diag)
        lines += (
            [
                "### Where the step dependence comes from (small tablet, force rule)",
                "",
                "Added after the force rule's half step had moved the disintegration time by more than 5 %: the same "
                "tablet with the Table 5.6 power-law front (which does not depend on the packing's pores, nor on the "
                "fragments carried away), and the model front with the model off. Front depth and wetted-zone porosity "
                "(Eq. 6.3's eps) at 1-4 s. Table: `docs/validation/break_up_diagnostics.csv`.",
                "",
                md_table(diag),
                "",
            ]
            + records["diagnostics"].text("runs")
            + diagnostics_text(diag)
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    return plans.main("break_up", __doc__, WORKDIR, disintegration_plan, run_all, section, argv)


if __name__ == "__main__":
    sys.exit(main())
