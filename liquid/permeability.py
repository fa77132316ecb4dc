"""Capillary pressure and permeability of the wetted tablet (thesis Eq. 6.2-6.3).

SI units: radii [m], surface tension [N/m], contact angle [rad], pressure [Pa],
permeability [m^2].
"""

from __future__ import annotations

import numpy as np


def capillary_pressure(r_c, surface_tension, contact_angle):
    """Young-Laplace capillary pressure ``Pc = gamma cos(theta) / r_c`` (Eq. 6.2, Eq. 1.5).

    Parameters
    ----------
    r_c : array_like
        Pore (capillary) radius at the front [m], > 0.
    surface_tension : float
        ``gamma`` [N/m].
    contact_angle : float
        ``theta`` [rad].

    Returns
    -------
    ndarray
        ``Pc`` [Pa].
    """
    r_c = np.asarray(r_c, float)
    if np.any(~(r_c > 0)):
        raise ValueError(f"r_c must be > 0, got {r_c!r}")
    return surface_tension * np.cos(contact_angle) / r_c


def carman_kozeny(r_p0, porosity, z):
    """Modified Carman-Kozeny intrinsic permeability (Eq. 6.3).

    ``K = (2 r_p0)^2 z / 180 * eps^3 / (1 - eps)^2``; ``z`` corrects the
    known overestimate of the Carman-Kozeny relation for tablets (Table 6.4).

    Parameters
    ----------
    r_p0 : array_like
        Initial particle radius [m].
    porosity : array_like
        Porosity of the wetted volume ``eps`` [-], in [0, 1).
    z : array_like
        Correction factor [-].

    Returns
    -------
    ndarray
        ``K`` [m^2].
    """
    eps = np.asarray(porosity, float)
    if np.any((eps < 0) | (eps >= 1)):
        raise ValueError(f"porosity must lie in [0, 1), got {eps!r}")
    return (2.0 * np.asarray(r_p0, float)) ** 2 * np.asarray(z, float) / 180.0 * eps**3 / (1.0 - eps) ** 2
