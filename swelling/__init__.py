"""Single-particle swelling physics: Eq. 4.1-4.4, 5.4-5.12 of the thesis.

Pure numpy/scipy, SI units, no YADE.  The public API is re-exported here.
"""

from .model import (
    RHO_WATER,
    SwellingCurve,
    absorption_ratio,
    advance_tau,
    curve_for,
    dimensionless_time,
    growth_factor,
    growth_factor_euler,
    growth_rate,
    max_radius,
    radius,
    radius_by_material,
    scale_inertia,
    scale_mass,
)
from .surface import available_surface_fraction, cap_area_sum, cap_heights

__all__ = [
    "RHO_WATER",
    "SwellingCurve",
    "absorption_ratio",
    "advance_tau",
    "available_surface_fraction",
    "cap_area_sum",
    "cap_heights",
    "curve_for",
    "dimensionless_time",
    "growth_factor",
    "growth_factor_euler",
    "growth_rate",
    "max_radius",
    "radius",
    "radius_by_material",
    "scale_inertia",
    "scale_mass",
]
