"""The break-up study's convergence verdicts (one tablet, the ensembles of packings, the larger tablet), and
which runs the verdicts leave out."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .plan import (
    CHECKS,
    FORMULATIONS,
    RULES,
    SETTINGS,
    TIGHTER_PREFIX,
    WORKDIR,
    disintegration_plan,
    packings,
    replicate_name,
)
from .tables import VARIANTS, check_column, replicates


def tighter_study_wanted(workdir: Path = WORKDIR) -> bool:
    """Whether the study at the tighter check's tolerance is to run: once that check holds over every packing."""
    return ensemble_converged(workdir, check="tighter") is True and ensemble_converged(workdir, "fixed") is not True


def not_wanted(workdir: Path) -> set[str]:
    """Study runs not to run (nor to list as pending): the tighter study's until its check holds; once it holds,
    the static study's runs at the default tolerance that had not run (superseded)."""
    plan = disintegration_plan(workdir)
    tighter = {n for n in plan if n.startswith(TIGHTER_PREFIX)}
    if not tighter_study_wanted(workdir):
        return tighter
    return {f"static_{s}_{f}" for s in SETTINGS for f in FORMULATIONS}


def converged(conv: pd.DataFrame, rule: str):
    """Whether ``rule``'s half step and half tolerance are both within 5 % (None: not both finished)."""
    if not len(conv) or "run" not in conv:
        return None
    d = conv.set_index("run")["disintegration_time_vs_default_pct"]
    checks = [RULES[rule] + r for r in ("small_half_step", "small_half_tol")]
    if not all(r in d and np.isfinite(d[r]) for r in checks):
        return None
    return all(abs(d[r]) <= 5.0 for r in checks)


def larger_converged(larger_table: tuple[pd.DataFrame, list[str]]):
    """Whether the larger tablet's check holds for both variants (True), fails or is undecided (False); None while
    its runs are pending."""
    df, pending = larger_table
    if pending or not len(df):
        return None
    return all(replicate_verdict(df[f"{v}_vs_default_pct"])[0] == "holds" for v in VARIANTS)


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


def ensemble_converged(workdir: Path = WORKDIR, check: str = "tied", replicated=None):
    """Whether the static rule's ensemble check (:data:`CHECKS`) holds over its packings (:func:`packings`, True)
    or fails or is undecided (False); None while its runs are pending.  ``replicated``: :func:`replicates`'s
    answer if already at hand."""
    rep, pending = replicated or replicates(workdir)
    runs = [replicate_name(s, x) for s in packings(check) for x in ("", *CHECKS[check].values())]
    if any(n in pending for n in runs) or not len(rep):
        return None
    rep = rep[rep["seed"].isin(packings(check))]
    return all(replicate_verdict(rep[check_column(check).format(v)])[0] == "holds" for v in VARIANTS)
