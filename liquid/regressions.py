"""Regressions for the Carman-Kozeny correction factor ``z`` (thesis section 6.3.1).

* PH101 tablets: ``z = 1.2293 eps^2.5896`` (power law over the three
  porosities of Table 6.4, Figure 6.4a).
* PH101/CCS tablets at 15 % porosity: ``z = 0.0097 - 0.0781 c_CCS`` with
  ``c_CCS`` the CCS mass fraction (0.02 for 2 %w/w; Figure 6.4b).
* Other porosities of PH101/CCS ("exponent method", Table 6.5): keep the
  prefactor 1.2293 and solve ``1.2293 * 0.15^b = z(15 %)`` for ``b``, then
  ``z(eps) = 1.2293 eps^b``.

The coefficients are read from ``params/liquid.toml`` by the callers; the
defaults here are the printed values (section 6.3.1) so the functions can be
used stand-alone.
"""

from __future__ import annotations

import numpy as np

PH101_PREFACTOR = 1.2293
"""Prefactor of the PH101 power law ``z = A eps^b`` [-] (section 6.3.1)."""
PH101_EXPONENT = 2.5896
"""Exponent of the PH101 power law [-] (section 6.3.1)."""
CCS_INTERCEPT = 0.0097
"""Intercept of the linear ``z(c_CCS)`` at 15 % porosity [-] (section 6.3.1)."""
CCS_SLOPE = -0.0781
"""Slope of the linear ``z(c_CCS)`` per unit mass fraction [-] (section 6.3.1)."""
REFERENCE_POROSITY = 0.15
"""Porosity at which the CCS regression was calibrated [-] (section 6.3.1)."""


def _check_porosity(eps):
    eps = np.asarray(eps, float)
    if np.any((eps <= 0) | (eps >= 1)):
        raise ValueError(f"porosity must lie in (0, 1), got {eps!r}")
    return eps


def z_ph101(porosity, prefactor=PH101_PREFACTOR, exponent=PH101_EXPONENT):
    """``z`` of pure PH101 tablets from the porosity power law (section 6.3.1).

    Parameters
    ----------
    porosity : array_like
        Initial tablet porosity ``eps0`` [-] (fraction, not percent).
    """
    return prefactor * _check_porosity(porosity) ** exponent


def z_ccs(c_ccs, intercept=CCS_INTERCEPT, slope=CCS_SLOPE):
    """``z`` of PH101/CCS tablets at 15 % porosity from the CCS mass fraction (section 6.3.1).

    Parameters
    ----------
    c_ccs : array_like
        CCS mass fraction [-] (0.02 for 2 %w/w).
    """
    c = np.asarray(c_ccs, float)
    if np.any((c < 0) | (c > 1)):
        raise ValueError(f"c_ccs is a mass fraction in [0, 1], got {c!r}")
    z = intercept + slope * c
    if np.any(z <= 0):
        raise ValueError(f"the linear z(c_CCS) regression gives z <= 0 for c_ccs={c!r}; it was fitted for 0.02-0.08")
    return z


def exponent_for(z_ref, prefactor=PH101_PREFACTOR, reference_porosity=REFERENCE_POROSITY):
    """Exponent ``b`` with ``prefactor * reference_porosity^b = z_ref`` (Table 6.5 method)."""
    if not z_ref > 0:
        raise ValueError(f"z_ref must be > 0, got {z_ref!r}")
    return float(np.log(z_ref / prefactor) / np.log(reference_porosity))


def z_exponent_method(porosity, z_ref, prefactor=PH101_PREFACTOR, reference_porosity=REFERENCE_POROSITY):
    """``z(eps) = prefactor * eps^b`` with ``b`` from :func:`exponent_for` (Table 6.5).

    Parameters
    ----------
    porosity : array_like
        Target porosity [-].
    z_ref : float
        ``z`` of the same formulation at ``reference_porosity`` (Table 6.4, or
        :func:`z_ccs`).
    """
    b = exponent_for(z_ref, prefactor, reference_porosity)
    return prefactor * _check_porosity(porosity) ** b
