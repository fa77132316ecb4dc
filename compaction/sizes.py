"""Particle size distributions of the DEM packings (Table 5.2, Appendix A.2 script).

* ``thesis``: radii uniform on ``r_mean (1 +- r_rel_fuzz)`` (YADE ``makeCloud``
  with ``rRelFuzz``; 0.18 for PH101, 0.15 for CCS).
* ``measured``: a log-normal fitted to D10/D50/D90 of Table 5.2.  The QICPIC
  distributions are volume-weighted (Q3, the instrument's default report);
  spheres are drawn from the number distribution, which for a log-normal has
  the same ``sigma`` and median ``D50 exp(-3 sigma^2)`` (Hatch-Choate).
  ``basis="number"`` skips the conversion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

Z10, Z90 = norm.ppf(0.1), norm.ppf(0.9)


@dataclass(frozen=True)
class LogNormal:
    """Log-normal diameter distribution: ``ln d ~ N(ln median, sigma^2)``.

    Attributes
    ----------
    median : float
        Median diameter [m].
    sigma : float
        Standard deviation of ``ln d`` [-].
    """

    median: float
    sigma: float

    def quantile(self, p):
        """Diameter [m] below which a fraction ``p`` lies."""
        return self.median * np.exp(self.sigma * norm.ppf(p))

    def number_from_volume(self) -> "LogNormal":
        """Number-weighted distribution of a volume-weighted one (Hatch-Choate: median x exp(-3 sigma^2))."""
        return LogNormal(self.median * np.exp(-3.0 * self.sigma**2), self.sigma)


def fit_lognormal(d10: float, d50: float, d90: float) -> LogNormal:
    """Least-squares log-normal through D10, D50, D90 (in log space) [m]."""
    if not 0 < d10 < d50 < d90:
        raise ValueError(f"need 0 < d10 < d50 < d90, got {d10!r}, {d50!r}, {d90!r}")
    z = np.array([Z10, 0.0, Z90])
    y = np.log([d10, d50, d90])
    sigma, mu = np.polyfit(z, y, 1)
    return LogNormal(float(np.exp(mu)), float(sigma))


def thesis_radii(n: int, r_mean: float, r_rel_fuzz: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` radii uniform on ``r_mean (1 +- r_rel_fuzz)`` [m] (YADE makeCloud's rRelFuzz)."""
    return r_mean * (1.0 + rng.uniform(-r_rel_fuzz, r_rel_fuzz, n))


def measured_radii(
    n: int, dist: LogNormal, rng: np.random.Generator, basis: str = "volume", clip=(0.02, 0.98)
) -> np.ndarray:
    """``n`` radii [m] from a fitted log-normal, truncated to the ``clip`` quantiles of the number distribution."""
    if basis not in ("volume", "number"):
        raise ValueError(f"basis must be 'volume' or 'number', got {basis!r}")
    num = dist.number_from_volume() if basis == "volume" else dist
    p = rng.uniform(clip[0], clip[1], n)
    return 0.5 * num.quantile(p)
