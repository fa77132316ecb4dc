"""The break-up study's plan: its tablets, settings and checks, and every run by name (no run is read here)."""

from __future__ import annotations

from pathlib import Path

from disintegration.config import DEFAULTS
from runfolder.files import PROJECT_ROOT

WORKDIR = PROJECT_ROOT / "runs" / "break_up"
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
