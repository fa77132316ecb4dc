"""Running the break-up study: what is missing, one run at a time, the cost references after their runs."""

from __future__ import annotations

from pathlib import Path

from ..plans import finished, run_one
from .checks import not_wanted
from .plan import RULES, WORKDIR, compaction_plan, disintegration_plan, off_plan
from .study import table
from .tables import DIAGNOSTICS, convergence, diagnostics, larger, replicates


def recorded_runs(workdir: Path = WORKDIR) -> set[str]:
    """The plan's runs not finished in ``workdir`` whose rows are in the committed tables (not re-run)."""
    plan = disintegration_plan(workdir)
    pending = set(table(workdir)[1]) | set(convergence(workdir)[1]) | set(replicates(workdir)[1])
    pending |= set(larger(workdir)[1])
    diag = diagnostics(workdir)
    kept = set(diag["run"]) if len(diag) else set()
    pending |= {n for n in DIAGNOSTICS if n not in kept}
    pending |= not_wanted(workdir)
    return {n for n, p in plan.items() if finished(p) is None and n not in pending}


def run_all(workdir: Path = WORKDIR, only: str | None = None, threads: int = 1) -> list[str]:
    """Run the missing compactions and disintegrations one at a time; returns the runs still missing."""

    plan = disintegration_plan(workdir)
    recorded = recorded_runs(workdir)

    skip = not_wanted(workdir)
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
