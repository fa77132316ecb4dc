"""The break-up section of ``docs/validation.md``: the study, the convergence checks and their verdicts in words."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from disintegration.config import DEFAULTS
from runfolder.files import write_csv

from ..plans import Record
from ..sections import md_table
from .checks import converged, ensemble_converged, larger_converged, replicate_verdict
from .plan import (
    CHECKS,
    END_TIME,
    FIXED_SEEDS,
    LARGER_FORMULATION,
    LARGER_SEEDS,
    MORE_SEEDS,
    REPLICATE_SEEDS,
    RULES,
    SCALE,
    SEED,
    SMALL,
    SMALL_SETTING,
    WORKDIR,
    packings,
    seeds_of_the_small_tablet,
)
from .study import RESOLVED, ranking_text, table, trend_summary, trend_text
from .tables import (
    CONVERGENCE_CSV,
    CSV,
    DIAGNOSTICS_CSV,
    LARGER_CSV,
    REPLICATES_CSV,
    VARIANTS,
    check_column,
    convergence,
    diagnostics,
    larger,
    replicates,
    variant_of,
)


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
        done = mine.dropna(subset=[check_column(check).format(v) for v in VARIANTS])
        if len(done) == len(mine) and len(mine):
            default = variant_of(CHECKS[check].get("default", "")) + "_disintegration_time_s"
            out.append(f"{text} over all {len(done)} packings: " + _verdicts(done, default, check_column(check)))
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
        x = rep[check_column("fixed").format(v)]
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
        "`make validate-break-up` (`campaigns/break_up/`); opt-in model `wet_bonds = 1` "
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
