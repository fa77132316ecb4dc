"""Single-particle swelling model (thesis Eq. 4.1-4.4 and 5.4-5.5, 5.10-5.12).

The model of Sweijen et al. (2017), as used in the thesis, for a sphere of
initial radius ``r0`` and true density ``rho_s`` taking up water of density
``rho_w``::

    Q(r)  = rho_w r^3 / (rho_s r0^3) - rho_w / rho_s + 1            (Eq. 5.5)
    dr/dt = f_w D rho_s / (r rho_w) * (Q_max - Q) / Q               (Eq. 5.4)

Self-similarity
---------------
With ``x = r / r0``, ``a = rho_w / rho_s`` and the dimensionless time
``tau = f_w D t / r0**2`` the ODE becomes ``dx/dtau = (Q_max - Q) / (a x Q)``,
which depends only on ``a`` and ``Q_max``.  Its inverse has a closed form:
with ``c = x_max`` (where ``Q = Q_max``)::

    tau(x) = -a (x^2 - 1) / 2 + Q_max [F(x) - F(1)]
    F(s)   = ln((s^2 + c s + c^2) / (c - s)^2) / (6 c)
             - arctan((2 s + c) / (c sqrt 3)) / (c sqrt 3)

(``F' = s / (c^3 - s^3)``; derived here, not in the thesis).  A
:class:`SwellingCurve` tabulates ``x(tau)`` once per material from this exact
expression and evaluates many particles at once by monotone interpolation
polished with vectorised Newton steps on the closed form - no per-particle ODE
solves.  Time-varying ``f_w`` is handled by accumulating ``tau`` per particle
(:func:`advance_tau`).

All quantities are SI: radii [m], D [m^2/s], densities [kg/m^3], t [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PchipInterpolator

RHO_WATER = 1000.0
"""Density of water [kg/m^3] used as the default ``rho_w`` (thesis Appendix A.2 scripts)."""

_SQRT3 = np.sqrt(3.0)


def _check_q_max(q_max):
    q_max = np.asarray(q_max, dtype=float)
    if np.any(~np.isfinite(q_max)) or np.any(q_max < 1.0):
        raise ValueError(f"q_max must be >= 1 (absorbed + dry mass over dry mass), got {q_max!r}")
    return q_max


def absorption_ratio(r, r0, rho_s, rho_w=RHO_WATER):
    """Absorption ratio ``Q`` of a swollen sphere (thesis Eq. 4.1 / 5.5).

    Parameters
    ----------
    r : array_like
        Current radius [m].
    r0 : array_like
        Dry (initial) radius [m].
    rho_s : array_like
        True density of the dry solid [kg/m^3].
    rho_w : float, optional
        Density of the absorbed liquid [kg/m^3].

    Returns
    -------
    ndarray
        ``(m_w + m_s) / m_s`` [-]; equal to 1 at ``r = r0``.
    """
    r = np.asarray(r, dtype=float)
    r0 = np.asarray(r0, dtype=float)
    a = rho_w / np.asarray(rho_s, dtype=float)
    return a * (r / r0) ** 3 - a + 1.0


def max_radius(r0, q_max, rho_s, rho_w=RHO_WATER):
    """Radius at which ``Q = Q_max``, the end state of Eq. 5.4 (closed form).

    Solving Eq. 5.5 for ``Q = Q_max`` gives
    ``r_max = r0 * (1 + (Q_max - 1) rho_s / rho_w) ** (1/3)``.

    Parameters
    ----------
    r0 : array_like
        Dry radius [m].
    q_max : array_like
        Maximum absorption ratio [g/g], >= 1.
    rho_s : array_like
        True density [kg/m^3].
    rho_w : float, optional
        Liquid density [kg/m^3].

    Returns
    -------
    ndarray
        Maximum radius [m].
    """
    q_max = _check_q_max(q_max)
    return np.asarray(r0, dtype=float) * np.cbrt(1.0 + (q_max - 1.0) * np.asarray(rho_s, float) / rho_w)


def growth_rate(r, r0, D, q_max, rho_s, rho_w=RHO_WATER, f_w=1.0):
    """Radial growth rate ``dr/dt`` (thesis Eq. 5.4; Eq. 4.4 for ``f_w = 1``).

    Parameters
    ----------
    r : array_like
        Current radius [m].
    r0 : array_like
        Dry radius [m].
    D : array_like
        Diffusion coefficient of water in the particle [m^2/s].
    q_max : array_like
        Maximum absorption ratio [-].
    rho_s : array_like
        True density [kg/m^3].
    rho_w : float, optional
        Liquid density [kg/m^3].
    f_w : array_like, optional
        Fraction of the particle surface available to the liquid [-]
        (Eq. 5.6).

    Returns
    -------
    ndarray
        ``dr/dt`` [m/s]; zero at ``r = max_radius(...)``.
    """
    q_max = _check_q_max(q_max)
    r = np.asarray(r, dtype=float)
    q = absorption_ratio(r, r0, rho_s, rho_w)
    return np.asarray(f_w, float) * np.asarray(D, float) * np.asarray(rho_s, float) / (r * rho_w) * (q_max - q) / q


def growth_factor(r_old, r_new):
    """Growth factor ``f = r(t + dt) / r(t)`` (thesis Eq. 5.10, exact form)."""
    return np.asarray(r_new, dtype=float) / np.asarray(r_old, dtype=float)


def growth_factor_euler(r, drdt, dt):
    """Linearised growth factor ``f = 1 + dt/r * dr/dt`` as printed in Eq. 5.10.

    The thesis updates radii with this explicit step every ``M dt``; the exact
    solution (:class:`SwellingCurve`) does not need it, but it is kept so the
    thesis scheme can be reproduced.

    Parameters
    ----------
    r : array_like
        Radius at ``t`` [m].
    drdt : array_like
        Growth rate at ``t`` [m/s] (:func:`growth_rate`).
    dt : float
        Update interval ``M * Delta t`` [s].
    """
    return 1.0 + dt / np.asarray(r, float) * np.asarray(drdt, float)


def scale_mass(mass, f):
    """Mass after growth by ``f`` (thesis Eq. 5.11): ``m f^3`` [kg]."""
    return np.asarray(mass, float) * np.asarray(f, float) ** 3


def scale_inertia(inertia, f):
    """Moment(s) of inertia after growth by ``f`` (thesis Eq. 5.12): ``J f^5``.

    ``inertia`` may be ``(N,)`` or ``(N, 3)`` (all three principal components
    are scaled; the thesis script left the z component unscaled).
    """
    inertia = np.asarray(inertia, float)
    f = np.asarray(f, float)
    if inertia.ndim == 2 and f.ndim == 1:
        f = f[:, None]
    return inertia * f**5


def dimensionless_time(t, r0, D, f_w=1.0):
    """``tau = f_w D t / r0^2`` [-] for constant ``f_w``."""
    return np.asarray(f_w, float) * np.asarray(D, float) * np.asarray(t, float) / np.asarray(r0, float) ** 2


def advance_tau(tau, dt, r0, D, f_w):
    """Accumulate dimensionless time over an interval with (piecewise) constant ``f_w``.

    Parameters
    ----------
    tau : array_like
        Dimensionless time reached so far per particle [-].
    dt : float or array_like
        Physical interval [s]; zero (or masked to zero) for dry particles.
    r0 : array_like
        Dry radii [m].
    D : array_like
        Diffusion coefficients [m^2/s].
    f_w : array_like
        Available-surface fraction during the interval [-].

    Returns
    -------
    ndarray
        ``tau + f_w D dt / r0^2``.
    """
    return np.asarray(tau, float) + dimensionless_time(dt, r0, D, f_w)


@dataclass(frozen=True)
class SwellingCurve:
    """Exact dimensionless swelling curve ``x(tau)`` for one material.

    Parameters
    ----------
    q_max : float
        Maximum absorption ratio [-] (>= 1).
    rho_ratio : float
        ``rho_s / rho_w`` [-] (> 0).
    n_table : int, optional
        Table size for the initial guess; accuracy comes from the Newton
        polish, not from the table.

    Notes
    -----
    The curve is parametrised by ``s = -ln(1 - (x - 1)/(x_max - 1))`` in
    ``[0, inf)`` so the exponential approach to ``x_max`` is resolved
    uniformly; ``tau(s)`` is monotone and asymptotically linear, so
    evaluations beyond the table end start from a linear extrapolation.
    """

    q_max: float
    rho_ratio: float
    n_table: int = 400
    _s: np.ndarray = field(init=False, repr=False, compare=False)
    _tau: np.ndarray = field(init=False, repr=False, compare=False)
    _guess: PchipInterpolator = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_q_max(self.q_max)
        if not self.rho_ratio > 0:
            raise ValueError(f"rho_ratio must be > 0, got {self.rho_ratio!r}")
        s = np.concatenate([[0.0], np.geomspace(1e-8, 60.0, self.n_table - 1)])
        tau = self.tau_of_s(s) if self.q_max > 1.0 else np.zeros_like(s)
        object.__setattr__(self, "_s", s)
        object.__setattr__(self, "_tau", tau)
        if self.q_max > 1.0:
            object.__setattr__(self, "_guess", PchipInterpolator(tau, s, extrapolate=False))

    @property
    def a(self) -> float:
        """``rho_w / rho_s`` [-]."""
        return 1.0 / self.rho_ratio

    @property
    def x_max(self) -> float:
        """``r_max / r0`` [-] (closed form of :func:`max_radius`)."""
        return float(np.cbrt(1.0 + (self.q_max - 1.0) * self.rho_ratio))

    def _F(self, x, log_c_minus_x):
        c = self.x_max
        q = x * x + c * x + c * c
        return (np.log(q) - 2.0 * log_c_minus_x) / (6.0 * c) - np.arctan((2.0 * x + c) / (c * _SQRT3)) / (c * _SQRT3)

    def tau_of_s(self, s):
        """Dimensionless time at curve parameter ``s`` (exact)."""
        s = np.asarray(s, float)
        c = self.x_max
        x = 1.0 + (c - 1.0) * (-np.expm1(-s))
        log_cmx = np.log(c - 1.0) - s  # ln(c - x), exact even as x -> c
        f1 = self._F(np.ones(1), np.log(np.array([c - 1.0])))[0]
        return -self.a * (x * x - 1.0) / 2.0 + self.q_max * (self._F(x, log_cmx) - f1)

    def tau_of_x(self, x):
        """Dimensionless time to swell from ``x = 1`` to ``x`` (exact; ``inf`` at ``x_max``)."""
        x = np.asarray(x, float)
        c = self.x_max
        if np.any((x < 1.0) | (x > c)):
            raise ValueError(f"x must lie in [1, x_max={c:.6g}]")
        with np.errstate(divide="ignore"):
            s = -np.log1p(-(x - 1.0) / (c - 1.0))
        return self.tau_of_s(s)

    def _dtau_ds(self, s):
        # dtau/ds = dtau/dx * dx/ds; with dtau/dx = x Q / ((c - x)(c^2 + c x + x^2)) and
        # dx/ds = c - x the singular factor cancels: dtau/ds = x Q / (c^2 + c x + x^2) > 0.
        c = self.x_max
        x = 1.0 + (c - 1.0) * (-np.expm1(-np.asarray(s, float)))
        q_abs = self.a * (x**3 - 1.0) + 1.0
        return x * q_abs / (c * c + c * x + x * x)

    def x(self, tau):
        """Swelling ratio ``r / r0`` at dimensionless time ``tau`` (vectorised).

        Parameters
        ----------
        tau : array_like
            ``f_w D t / r0^2`` [-], >= 0 (negative values are treated as 0).

        Returns
        -------
        ndarray
            ``x`` in ``[1, x_max)``, accurate to ~1e-12 relative.
        """
        tau = np.maximum(np.asarray(tau, float), 0.0)
        if self.q_max == 1.0:
            return np.ones_like(tau)
        s = self._guess(tau)
        beyond = tau > self._tau[-1]
        if np.any(beyond):
            slope = self._dtau_ds(self._s[-1])
            s = np.where(beyond, self._s[-1] + (tau - self._tau[-1]) / slope, s)
        for _ in range(4):
            s = np.maximum(s - (self.tau_of_s(s) - tau) / self._dtau_ds(s), 0.0)
        c = self.x_max
        return 1.0 + (c - 1.0) * (-np.expm1(-s))

    def radius(self, tau, r0):
        """Radius [m] for dry radii ``r0`` [m] at dimensionless times ``tau``."""
        return np.asarray(r0, float) * self.x(tau)


def radius(t, r0, D, q_max, rho_s, rho_w=RHO_WATER, f_w=1.0):
    """Radius after swelling for a time ``t`` with constant ``f_w`` (Eq. 5.4 solved exactly).

    Broadcasts over arrays of ``t``, ``r0`` and ``f_w`` for one material
    (scalar ``D``, ``q_max``, ``rho_s``); for several materials call it once
    per material or use :class:`SwellingCurve` directly.

    Parameters
    ----------
    t : array_like
        Time since wetting [s] (negative -> dry, ``r0``).
    r0 : array_like
        Dry radius [m].
    D : float
        Diffusion coefficient [m^2/s].
    q_max : float
        Maximum absorption ratio [-].
    rho_s : float
        True density [kg/m^3].
    rho_w : float, optional
        Liquid density [kg/m^3].
    f_w : array_like, optional
        Available-surface fraction [-] (Eq. 5.6).

    Returns
    -------
    ndarray
        Radius [m].
    """
    curve = curve_for(q_max, rho_s, rho_w)
    return curve.radius(dimensionless_time(t, r0, D, f_w), r0)


_CURVES: dict[tuple[float, float], SwellingCurve] = {}


def curve_for(q_max, rho_s, rho_w=RHO_WATER) -> SwellingCurve:
    """Cached :class:`SwellingCurve` for a material (one table per ``(Q_max, rho_s/rho_w)``)."""
    key = (float(q_max), float(rho_s) / float(rho_w))
    if key not in _CURVES:
        _CURVES[key] = SwellingCurve(q_max=key[0], rho_ratio=key[1])
    return _CURVES[key]


def radius_by_material(tau, r0, material_index, curves):
    """Radii of a mixed packing: one :class:`SwellingCurve` per material.

    Parameters
    ----------
    tau : (N,) array_like
        Accumulated dimensionless time per particle [-] (0 for dry ones).
    r0 : (N,) array_like
        Dry radii [m].
    material_index : (N,) array_like of int
        Index into ``curves`` per particle.
    curves : sequence of SwellingCurve
        Curve of each material.

    Returns
    -------
    (N,) ndarray
        Radii [m].
    """
    tau = np.asarray(tau, float)
    r0 = np.asarray(r0, float)
    idx = np.asarray(material_index, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= len(curves)):
        raise ValueError(f"material_index must lie in [0, {len(curves) - 1}]")
    x = np.ones_like(tau)
    for k, curve in enumerate(curves):
        sel = idx == k
        if np.any(sel):
            x[sel] = curve.x(tau[sel])
    return r0 * x
