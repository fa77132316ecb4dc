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

from .. import plans
from .checks import (
    converged,
    ensemble_converged,
    larger_converged,
    replicate_verdict,
    tighter_study_wanted,
)
from .plan import (
    BASE,
    CHECKS,
    END_TIME,
    FIXED_HOLD,
    FIXED_SEEDS,
    FORMULATIONS,
    LARGER_FORMULATION,
    LARGER_SEEDS,
    LARGER_VARIANTS,
    MORE_SEEDS,
    QUARTER_TOL,
    REPLICATE_SEEDS,
    RULES,
    SCALE,
    SEED,
    SETTINGS,
    SMALL,
    SMALL_SETTING,
    TIGHTER_CHECK,
    TIGHTER_PREFIX,
    VARIANT_RUNS,
    WORKDIR,
    compact_name,
    compaction_plan,
    disintegration_plan,
    larger_compact_name,
    larger_name,
    off_plan,
    packings,
    replicate_name,
    seeds_of_the_small_tablet,
    small_compact_name,
)
from .report import (
    RULE_TEXT,
    convergence_text,
    diagnostics_text,
    larger_summary,
    larger_text,
    lead_text,
    replicates_text,
    section,
)
from .runner import (
    recorded_runs,
    run_all,
)
from .study import (
    MINIMUM,
    NONE,
    POROSITY_ORDER,
    RESOLVED,
    SERIES,
    ranking_text,
    series_verdict,
    table,
    trend_summary,
    trend_text,
)
from .tables import (
    COLUMNS,
    CONVERGENCE_CSV,
    CONVERGENCE_RUNS,
    CSV,
    DIAGNOSTICS,
    DIAGNOSTICS_CSV,
    FRONT_TIMES,
    LARGER_CSV,
    REPLICATES_CSV,
    VARIANTS,
    convergence,
    diagnostics,
    larger,
    replicates,
)

__all__ = [
    "BASE",
    "CHECKS",
    "COLUMNS",
    "CONVERGENCE_CSV",
    "CONVERGENCE_RUNS",
    "CSV",
    "DIAGNOSTICS",
    "DIAGNOSTICS_CSV",
    "END_TIME",
    "FIXED_HOLD",
    "FIXED_SEEDS",
    "FORMULATIONS",
    "FRONT_TIMES",
    "LARGER_CSV",
    "LARGER_FORMULATION",
    "LARGER_SEEDS",
    "LARGER_VARIANTS",
    "MINIMUM",
    "MORE_SEEDS",
    "NONE",
    "POROSITY_ORDER",
    "QUARTER_TOL",
    "REPLICATES_CSV",
    "REPLICATE_SEEDS",
    "RESOLVED",
    "RULES",
    "RULE_TEXT",
    "SCALE",
    "SEED",
    "SERIES",
    "SETTINGS",
    "SMALL",
    "SMALL_SETTING",
    "TIGHTER_CHECK",
    "TIGHTER_PREFIX",
    "VARIANTS",
    "VARIANT_RUNS",
    "WORKDIR",
    "compact_name",
    "compaction_plan",
    "converged",
    "convergence",
    "convergence_text",
    "diagnostics",
    "diagnostics_text",
    "disintegration_plan",
    "ensemble_converged",
    "larger",
    "larger_compact_name",
    "larger_converged",
    "larger_name",
    "larger_summary",
    "larger_text",
    "lead_text",
    "off_plan",
    "packings",
    "ranking_text",
    "recorded_runs",
    "replicate_name",
    "replicate_verdict",
    "replicates",
    "replicates_text",
    "run_all",
    "section",
    "seeds_of_the_small_tablet",
    "series_verdict",
    "small_compact_name",
    "table",
    "tighter_study_wanted",
    "trend_summary",
    "trend_text",
    "main",
]


def main(argv=None) -> int:
    return plans.main("break_up", __doc__, WORKDIR, disintegration_plan, run_all, section, argv)
