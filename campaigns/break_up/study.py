"""The break-up study table (setting x formulation) and what it shows: the ranking by disintegration time, and
the two series the literature speaks of (section 6.4), times within the convergence criterion not ordered."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..plans import Record, finished
from .checks import not_wanted
from .plan import END_TIME, WORKDIR, disintegration_plan
from .tables import COLUMNS, CSV, run_row


def table(workdir: Path = WORKDIR, record: Record | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The study table (setting x formulation) from the finished runs or, where a run's folder is gone, the
    ``record`` (default: the committed table), and the names still pending."""
    record = record or Record(CSV, ("setting", "formulation"), measured="dem_steps")
    rows, pending = [], []
    skip = not_wanted(workdir)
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
        rows.append(dict(run_row(name, man), setting=setting, formulation="PH101" + form))
    df = pd.DataFrame(rows, columns=COLUMNS + ["run"])
    return df[COLUMNS], pending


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


def ranking_text(df: pd.DataFrame) -> list[str]:
    """One line per setting: the formulations from the fastest to disintegrate to the slowest, ``~`` where two
    neighbours are within :data:`RESOLVED` of each other (not ranked)."""
    lines = []
    for setting, g in df.groupby("setting", sort=False):
        t = dict(zip(g["formulation"], g["disintegration_time_s"].astype(float)))
        lines.append(f"- `{setting}`: " + _ordered(list(t), t))
    return lines
