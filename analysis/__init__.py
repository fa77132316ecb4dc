"""Analysis of simulated tablets: normalised swelling, porosity, pore sizes, reports.

Pure Python (numpy, scipy, pandas, porespy, matplotlib), no YADE; runs in a
separate process on exported data (porespy cannot be imported inside YADE).
"""

from .curves import minmax_scale, normalised_swelling, normalised_time, rmse, rmse_on_grid, time_of_max

__all__ = ["minmax_scale", "normalised_swelling", "normalised_time", "rmse", "rmse_on_grid", "time_of_max"]
