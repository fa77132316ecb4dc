"""How many particles a scaled-down DEM tablet holds (Appendix A.2 script, Table 5.4).

The thesis simulates a cylinder of radius 1 mm and height 1 mm cut out of the
real tablet (10 mm x ~2 mm).  The solid in it is the real tablet's, scaled by
volume: ``N_i = V_sim (1 - eps) rho_mix w_i / m_p,i`` with ``rho_mix`` the
mass-weighted harmonic mean of the true densities and ``m_p,i`` the mass of a
sphere of the material's mean DEM radius (the script's rule; with
``r (1 +- fuzz)`` uniform radii the actual solid volume is
``E[(1+u)^3] = 1 + fuzz^2`` times larger, see :func:`solid_volume_bias`).
"""

from __future__ import annotations

import math
from typing import Mapping


def mixture_density(mass_fractions: Mapping[str, float], densities: Mapping[str, float]) -> float:
    """True density of a mixture ``(sum w_i / rho_i)^-1`` [kg/m^3] (Appendix A.2, rho_mix)."""
    return 1.0 / sum(w / densities[m] for m, w in mass_fractions.items())


def particle_counts(
    mass_fractions: Mapping[str, float],
    densities: Mapping[str, float],
    mean_radii: Mapping[str, float],
    porosity: float,
    sim_radius: float = 1e-3,
    sim_height: float = 1e-3,
) -> dict[str, int]:
    """Particle number per material in the simulated tablet (Appendix A.2, lines 57-67).

    Parameters
    ----------
    mass_fractions : Mapping[str, float]
        Mass fraction per material [-], summing to 1.
    densities : Mapping[str, float]
        True densities [kg/m^3].
    mean_radii : Mapping[str, float]
        Mean DEM radius per material [m].
    porosity : float
        Porosity of the real tablet [-].
    sim_radius, sim_height : float, optional
        Simulated cylinder [m] (thesis: 1 mm x 1 mm).

    Returns
    -------
    dict[str, int]
        Rounded particle counts.
    """
    if not 0.0 < porosity < 1.0:
        raise ValueError(f"porosity must lie in (0, 1), got {porosity!r}")
    v_sim = math.pi * sim_radius**2 * sim_height
    rho_mix = mixture_density(mass_fractions, densities)
    solid_mass = v_sim * (1.0 - porosity) * rho_mix
    out = {}
    for m, w in mass_fractions.items():
        m_p = 4.0 / 3.0 * math.pi * mean_radii[m] ** 3 * densities[m]
        out[m] = int(round(solid_mass * w / m_p))
    return out


def solid_volume_bias(r_rel_fuzz: float) -> float:
    """``E[(1 + u)^3]`` for ``u`` uniform on ``[-fuzz, fuzz]``: solid volume of uniform radii over ``N v(r_mean)``."""
    return 1.0 + r_rel_fuzz**2
