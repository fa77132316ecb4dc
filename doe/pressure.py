"""Target porosity -> compaction pressure.

Choice
------
A DoE point asks for an initial porosity ``eps0``; ``compact.py`` takes a pressure.
Two pieces are combined:

1. **A Heckel relation as the prior**, ``ln(1/eps) = k P + A`` (Heckel 1961, the usual
   pressure-porosity relation of pharmaceutical powders), fitted per formulation family
   to measured DEM compactions (a CSV: ``formulation, pressure_MPa,
   simulated_porosity_pct[, particles]``; by default ``docs/validation/compaction.csv``).
   Pure PH101 gets its own ``k`` and ``A`` (with three or more pressures: the Heckel line
   through the two measured pressures bracketing the target, since the data bend in
   Heckel coordinates; else a least-squares fit); a PH101/CCS formulation with two or more
   pressures the same, with one measured pressure PH101's slope ``k`` and its own
   intercept ``A`` through its point; a formulation without data uses PH101's relation.
   Where the CSV has a formulation at several scales, the rows whose particle count is
   closest to the DoE's tablet are used.
2. **A safeguarded secant search on the point's own compactions** (``method =
   "search"``, the default): the first compaction runs at the prior's pressure; the second
   shifts the prior's intercept through the first result (same ``k``); later ones are
   secant steps in ``(P, ln 1/eps)`` inside the bracket found so far, falling back to
   geometric bisection when a step leaves the bracket.  The search stops when the porosity
   is within ``tolerance`` (default 0.5 percentage points) of the target or after
   ``max_compactions``; the compaction closest to the target becomes the point's tablet,
   so nothing is compacted twice.  ``method = "relation"`` runs the prior's pressure once.

Why: the porosity at a pressure depends on the tablet scale (the wall zone of a
200-sphere die is most of it), so a relation fitted at one scale is only a starting
point at another; ``ln(1/eps)`` is close to linear in ``P`` over 100-400 MPa at every
scale measured here, so the secant converges in one or two extra compactions.
The accuracies measured are in ``docs/doe.md``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from compaction.pressure_search import (  # noqa: F401  (the DoE's names for them)
    HeckelRelation,
    SearchStep,
    fit_heckel,
    local_or_global,
    next_pressure,
    pd_groupby_mean,
    read_prior,
)


def family_relation(
    formulation: str, prior_csv, particles: int | None = None, target: float | None = None
) -> HeckelRelation:
    """The Heckel prior of ``formulation`` (rule in the module docstring).

    Parameters
    ----------
    formulation : str
        Name in ``params/formulations.toml``.
    prior_csv : path
        Measured compactions.
    particles : int, optional
        Spheres per DoE tablet, to pick among rows of different scale.
    target : float, optional
        Target porosity [-].  With three or more measured pressures the relation is the
        Heckel line through the two that bracket it (the data curve in Heckel coordinates,
        so a local line is closer than one global fit); otherwise, or outside the data, the
        least-squares fit.
    """
    import params

    df = read_prior(prior_csv)
    name = Path(prior_csv).name
    forms = params.load_formulations()
    unknown = sorted(set(df.formulation) - set(forms))
    if unknown:
        raise ValueError(f"{prior_csv}: unknown formulation {unknown[0]!r}")
    if particles is not None and "particles" in df:
        df = df.assign(_d=(df.particles - particles).abs()).sort_values("_d", kind="stable")
        df = df[df._d == df.groupby("formulation")._d.transform("min")].drop(columns="_d")
    df = df.assign(c_ccs=[forms[f].c_ccs for f in df.formulation])
    c = forms[formulation].c_ccs
    base = df[df.c_ccs == 0]
    if base.pressure_Pa.nunique() < 2:
        raise ValueError(f"{prior_csv}: needs pure-PH101 compactions at two or more pressures for the family slope")
    ph101 = local_or_global(base.pressure_Pa, base.porosity, f"PH101 in {name}", target)
    if c == 0:
        return ph101
    own = df[(df.c_ccs - c).abs() < 1e-9]
    if own.pressure_Pa.nunique() >= 2:
        return local_or_global(own.pressure_Pa, own.porosity, f"{formulation} in {name}", target)
    if len(own):
        y = float(np.mean(np.log(1.0 / own.porosity)))
        p = float(np.mean(own.pressure_Pa))
        return HeckelRelation(
            ph101.k, y - ph101.k * p, f"PH101 slope ({ph101.source}), intercept through {formulation} in {name}"
        )
    return HeckelRelation(ph101.k, ph101.A, f"PH101 relation (no {formulation} data in {name}): {ph101.source}")


def porosity_of(manifest: dict, measure: str = "voxel") -> float:
    """The porosity a DoE targets, read from a compaction manifest.

    Parameters
    ----------
    manifest : dict
        ``manifest.json`` of ``compact.py``.
    measure : {"voxel", "voxel_in_cylinder"}
        ``voxel``: ``porosity_voxel_final``, the thesis's simulated porosity (Table 5.8 column of
        ``docs/validation.md``); ``voxel_in_cylinder``: the same with the voxel box's corners
        outside the cylinder removed (``porosity_in_cylinder_final`` of the compact; the corner
        formula of ``campaigns.validation`` for compacts made before it was recorded).
    """
    r = manifest["results"]
    eps = float(r["porosity_voxel_final"])
    if measure == "voxel":
        return eps
    if measure == "voxel_in_cylinder":
        if r.get("porosity_in_cylinder_final") is not None:  # measured by compact.py itself (bridge.tablet_porosity)
            return float(r["porosity_in_cylinder_final"])
        import params  # an older compact: the corner share of a box centred on the die's axis
        from measures.voxels import porosity_inside_cylinder, voxel_box_corner_fraction

        par = manifest["parameters"]
        d50 = params.main_d50(par["formulation"])
        return float(
            porosity_inside_cylinder(
                eps, voxel_box_corner_fraction(r["tablet_radius_m"], par["voxel_box_shrink_d50"] * d50)
            )
        )
    raise ValueError(f"unknown porosity measure {measure!r}")
