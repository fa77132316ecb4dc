"""Target porosity -> compaction pressure for DoE points: the formulation-family prior.

The Heckel relation, its fit and the safeguarded secant search are
:mod:`compaction.pressure_search` (its docstring gives the method and why).  This module adds what
only the DoE needs: the prior per formulation family (:func:`family_relation`; pure PH101 its own
relation, a PH101/CCS formulation its own or PH101's slope through its point, a formulation without
data PH101's; rows of the tablet scale closest to the DoE's) and the porosity a point targets
(:func:`porosity_of`).  The accuracies measured are in ``docs/doe.md``.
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
