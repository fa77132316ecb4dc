"""Pure-Python pieces of DEM tablet compaction (no YADE): sizes, counts, loose fill, control quantities.

The YADE driver is ``yade_scripts/compact.py``.
"""

from .control import (
    CONVENTIONS,
    bulk_kinetic_energy,
    critical_timestep,
    cylinder_porosity,
    inertial_number,
    luding_knee_overlap,
    mean_overlap_over_radius,
    reported_pressure,
    target_punch_force,
    translational_kinetic_energy,
)
from .counts import mixture_density, particle_counts, solid_volume_bias
from .fill import fill_height, random_loose_fill
from .sizes import LogNormal, fit_lognormal, measured_radii, thesis_radii

__all__ = [
    "CONVENTIONS",
    "LogNormal",
    "bulk_kinetic_energy",
    "critical_timestep",
    "cylinder_porosity",
    "fill_height",
    "fit_lognormal",
    "inertial_number",
    "luding_knee_overlap",
    "mean_overlap_over_radius",
    "measured_radii",
    "mixture_density",
    "particle_counts",
    "random_loose_fill",
    "reported_pressure",
    "solid_volume_bias",
    "target_punch_force",
    "thesis_radii",
    "translational_kinetic_energy",
]
