"""Liquid transport into the tablet: front models and permeability (thesis Eq. 1.1, 1.9, 1.10, 6.1-6.4).

Pure numpy, SI units, no YADE.
"""

from .front import FrontIntegrator, PowerLaw, cai_yu, schuchard_berg, washburn
from .permeability import capillary_pressure, carman_kozeny
from .pores import FrontPoreState, PoreSampling, pore_radius_ahead, wetted_porosity
from .regressions import exponent_for, z_ccs, z_exponent_method, z_ph101

__all__ = [
    "FrontIntegrator",
    "FrontPoreState",
    "PoreSampling",
    "PowerLaw",
    "cai_yu",
    "capillary_pressure",
    "carman_kozeny",
    "exponent_for",
    "pore_radius_ahead",
    "schuchard_berg",
    "washburn",
    "wetted_porosity",
    "z_ccs",
    "z_exponent_method",
    "z_ph101",
]
