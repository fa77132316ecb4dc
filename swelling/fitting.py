"""Fits of the single-particle swelling model to measured radii (thesis Sec. 4.3.2-4.3.3).

The model (thesis Eq. 4.4, solved exactly by :mod:`swelling.model`) gives the
radius change of a particle of dry radius ``r0``::

    delta_r(t) = radius(t, r0, D, Q_max, rho_s) - r0

which is fitted by least squares (:func:`scipy.optimize.least_squares`) to
``delta_r(t) = r_p(t) - r_p(0)`` with ``r0 = r_p(0)``, the measured radius of
the first analysed frame, and ``t = 0`` at that frame (no time offset is
fitted: choose the first frame as the one where the liquid reaches the
particle).  Either ``D`` alone is fitted with ``Q_max`` given (the MCC grades,
whose ``Q_max`` was measured, Table 4.1) or ``D`` and ``Q_max`` together (the
disintegrants, Table 4.2).

Parametrisation and uncertainty
-------------------------------
The optimiser works on ``ln(D / (1 um^2/s))`` and ``ln(Q_max - 1)``: both are
O(1), unbounded, and keep ``D > 0`` and ``Q_max > 1``.  Residuals are in um.
The 95 % confidence intervals are Wald intervals on that scale from the
Jacobian covariance ``s^2 (J^T J)^-1`` (``s^2 = SSR / (n - p)``) with the
Student-t quantile for ``n - p`` degrees of freedom, mapped back (so they are
asymmetric in ``D`` and ``Q_max`` and never leave the physical range).
Standard errors on the linear scale follow by the delta method.  The first
point (``t = 0``, ``delta_r = 0`` by construction) carries no information and
is left out of the fit and of ``n``.  The RMSE is ``sqrt(SSR / n)`` [m] as in
Table 4.2.

Several particles of one material can be fitted jointly (shared ``D`` and
``Q_max``, each particle with its own ``r0``; :func:`fit_swelling_joint`) or
one by one and summarised as replicate mean and standard deviation
(:func:`replicate_summary`).  :func:`material_toml` writes the result as a
material entry of the project's parameter library.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import optimize, stats

from .model import RHO_WATER, SwellingCurve, max_radius

_UM = 1e6
_D_UNIT = 1e-12  # 1 um^2/s in m^2/s
_Q_MINUS_1_RANGE = (1e-3, 1e3)  # fitted Q_max in [1.001, 1001]


class FitError(ValueError):
    """The swelling model could not be fitted (too few points, no swelling, no convergence)."""


@dataclass(frozen=True)
class SwellingFit:
    """Result of fitting thesis Eq. 4.4 to one or several ``delta_r(t)`` curves.

    Attributes
    ----------
    D : float
        Diffusion coefficient [m^2/s].
    q_max : float
        Maximum absorption ratio [-] (fitted or fixed).
    D_ci95 : tuple of float
        95 % confidence interval of ``D`` [m^2/s].
    q_max_ci95 : tuple of float or None
        95 % confidence interval of ``q_max`` [-]; None if ``q_max`` was fixed.
    D_se : float
        Standard error of ``D`` [m^2/s].
    q_max_se : float or None
        Standard error of ``q_max`` [-]; None if fixed.
    fitted : tuple of str
        ``("D",)`` or ``("D", "q_max")``.
    r0 : tuple of float
        Dry radius of each curve [m].
    rho_s : float
        True density [kg/m^3].
    rho_w : float
        Liquid density [kg/m^3].
    rmse : float
        Root-mean-square residual [m].
    n_points : int
        Number of fitted points (``t > 0``).
    dof : int
        ``n_points - len(fitted)``.
    """

    D: float
    q_max: float
    D_ci95: tuple
    q_max_ci95: tuple | None
    D_se: float
    q_max_se: float | None
    fitted: tuple
    r0: tuple
    rho_s: float
    rho_w: float
    rmse: float
    n_points: int
    dof: int

    @property
    def delta_r_max(self):
        """Swelling capacity ``r_max - r0`` of each curve [m] (closed form, :func:`swelling.model.max_radius`)."""
        r0 = np.asarray(self.r0)
        return tuple(float(x) for x in max_radius(r0, self.q_max, self.rho_s, self.rho_w) - r0)

    def delta_r(self, t, r0=None):
        """Model radius change [m] at times ``t`` [s] for dry radius ``r0`` [m] (default: the first curve's)."""
        r0 = self.r0[0] if r0 is None else float(r0)
        curve = SwellingCurve(q_max=self.q_max, rho_ratio=self.rho_s / self.rho_w)
        return r0 * (curve.x(self.D * np.asarray(t, float) / r0**2) - 1.0)

    def to_dict(self):
        """JSON-ready dictionary (SI units; ``r0`` and ``delta_r_max`` scalars for one curve)."""
        out = asdict(self)
        out["D_ci95"] = list(self.D_ci95)
        out["q_max_ci95"] = None if self.q_max_ci95 is None else list(self.q_max_ci95)
        out["fitted"] = list(self.fitted)
        dr = self.delta_r_max
        out["r0"] = self.r0[0] if len(self.r0) == 1 else list(self.r0)
        out["delta_r_max"] = dr[0] if len(dr) == 1 else list(dr)
        return out


def _curves_from(curves):
    """Validate ``[(t, r), ...]`` -> list of (t [s], delta_r [m], r0 [m]) of the points with t > 0."""
    out = []
    if len(curves) == 0:
        raise FitError("no data to fit")
    for k, (t, r) in enumerate(curves):
        t = np.asarray(t, float).ravel()
        r = np.asarray(r, float).ravel()
        if t.shape != r.shape:
            raise FitError(f"curve {k}: t and r have different lengths ({t.size} and {r.size})")
        if t.size == 0:
            raise FitError(f"curve {k}: no points")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
            raise FitError(f"curve {k}: non-finite times or radii")
        order = np.argsort(t, kind="stable")
        t, r = t[order], r[order]
        if t[0] != 0.0:
            raise FitError(f"curve {k}: the first point must be at t = 0 (the dry radius r0), got t = {t[0]:g} s")
        if not r[0] > 0:
            raise FitError(f"curve {k}: the dry radius r0 = r(0) must be positive, got {r[0]:g} m")
        keep = t > 0
        if not np.any(keep):
            raise FitError(f"curve {k}: insufficient data: no point after t = 0")
        out.append((t[keep], r[keep] - r[0], float(r[0])))
    return out


def _predict(curves, log_d, q_max, rho_ratio):
    """Model delta_r [m] of every curve, concatenated; broadcasts ``log_d`` over a leading axis."""
    curve = SwellingCurve(q_max=float(q_max), rho_ratio=rho_ratio)
    D = np.exp(np.asarray(log_d, float))[..., None] * _D_UNIT
    parts = [r0 * (curve.x(D * t / r0**2) - 1.0) for t, _, r0 in curves]
    return np.concatenate(parts, axis=-1)


def _initial_guess(curves, q_fixed, rho_ratio, a):
    """Grid search: plateau-based ``Q_max`` candidates x log-spaced ``D`` spanning the time scales."""
    data = np.concatenate([dr for _, dr, _ in curves])
    if q_fixed is not None:
        q_grid = [q_fixed]
    else:
        # plateau estimate from the largest observed swelling ratio (Eq. 4.1 at the last radii)
        x_end = max(1.0 + np.max(dr) / r0 for _, dr, r0 in curves)
        q_plateau = a * (x_end**3 - 1.0) + 1.0
        q_grid = 1.0 + (q_plateau - 1.0) * np.array([0.8, 0.95, 1.02, 1.1, 1.25, 1.5, 2.0, 3.0, 5.0])
    # tau = D t / r0^2 at the last point between 1e-3 and 1e3 for some curve
    scales = [r0**2 / t[-1] for t, _, r0 in curves]
    log_d = np.log(np.geomspace(1e-3 * min(scales), 1e3 * max(scales), 61) / _D_UNIT)
    best = (np.inf, None, None)
    for q in q_grid:
        ssr = np.sum((_predict(curves, log_d, q, rho_ratio) - data) ** 2, axis=-1)
        k = int(np.argmin(ssr))
        if ssr[k] < best[0]:
            best = (ssr[k], log_d[k], q)
    return best[1], best[2]


def fit_swelling_joint(curves, rho_s, q_max=None, rho_w=RHO_WATER):
    """Fit thesis Eq. 4.4 with one ``D`` (and ``Q_max``) to several radius curves.

    Parameters
    ----------
    curves : sequence of (t, r)
        Per particle: times [s] (the first is 0) and radii [m]; ``r0 =
        r(0)`` and ``delta_r = r - r0``.
    rho_s : float
        True density of the dry particle [kg/m^3].
    q_max : float, optional
        Fixed maximum absorption ratio [-]; if None it is fitted.
    rho_w : float, optional
        Liquid density [kg/m^3].

    Returns
    -------
    SwellingFit

    Raises
    ------
    FitError
        Too few points (``n <= number of parameters``), no swelling, no
        convergence, or parameters that the data cannot identify.
    """
    if not (np.isfinite(rho_s) and rho_s > 0 and np.isfinite(rho_w) and rho_w > 0):
        raise FitError(f"densities must be positive, got rho_s={rho_s!r}, rho_w={rho_w!r}")
    if q_max is not None and not (np.isfinite(q_max) and q_max > 1.0):
        raise FitError(f"fixed q_max must be > 1, got {q_max!r}")
    data_curves = _curves_from(curves)
    fitted = ("D",) if q_max is not None else ("D", "q_max")
    n_par = len(fitted)
    data = np.concatenate([dr for _, dr, _ in data_curves])
    n = data.size
    if n <= n_par:
        raise FitError(f"insufficient data: {n} point(s) after t = 0 for {n_par} parameter(s)")
    if not np.max(data) > 0:
        raise FitError("no swelling: the radius never exceeds the first-frame radius")
    rho_ratio = rho_s / rho_w
    log_d0, q0 = _initial_guess(data_curves, q_max, rho_ratio, rho_w / rho_s)

    # search box on the optimiser scale: D within 1e-7..1e7 x r0^2 / t_end, 1.001 <= Q_max <= 1001
    scales = [r0**2 / t[-1] for t, _, r0 in data_curves]
    lo = [math.log(1e-7 * min(scales) / _D_UNIT)]
    hi = [math.log(1e7 * max(scales) / _D_UNIT)]
    if q_max is None:
        lo.append(math.log(_Q_MINUS_1_RANGE[0]))
        hi.append(math.log(_Q_MINUS_1_RANGE[1]))

    def unpack(p):
        q = q_max if q_max is not None else 1.0 + math.exp(p[1])
        return p[0], q

    def residuals(p):
        log_d, q = unpack(p)
        return (_predict(data_curves, log_d, q, rho_ratio) - data) * _UM

    p0 = [log_d0] if q_max is not None else [log_d0, math.log(q0 - 1.0)]
    p0 = np.clip(p0, np.add(lo, 1e-9), np.subtract(hi, 1e-9))
    try:
        res = optimize.least_squares(
            residuals, p0, bounds=(lo, hi), method="trf", jac="3-point",
            xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200 * n_par,
        )  # fmt: skip
    except (ValueError, FloatingPointError, OverflowError) as exc:
        raise FitError(f"fit failed: {exc}") from None
    if not res.success or res.status <= 0 or not np.all(np.isfinite(res.x)):
        raise FitError(f"fit did not converge: {res.message}")
    at_bound = np.isclose(res.x, lo, rtol=0, atol=1e-6) | np.isclose(res.x, hi, rtol=0, atol=1e-6)
    if np.any(at_bound):
        names = ", ".join(np.array(fitted)[at_bound])
        raise FitError(
            f"fit did not converge: {names} ran to the edge of the search range "
            "(no plateau in the data? fix q_max and fit D only)"
        )
    log_d, q_fit = unpack(res.x)
    ssr = float(np.sum(res.fun**2))
    dof = n - n_par
    # covariance on the optimiser scale from the Jacobian (um residuals)
    _, sv, vt = np.linalg.svd(res.jac, full_matrices=False)
    if sv.size < n_par or sv[-1] <= 1e-10 * sv[0]:
        raise FitError(
            "parameters are not identifiable from these data (e.g. the video ends before the plateau: "
            "fix q_max and fit D only)"
        )
    cov = (vt.T / sv**2) @ vt * (ssr / dof)
    se = np.sqrt(np.diag(cov))
    tq = float(stats.t.ppf(0.975, dof))
    D = math.exp(log_d) * _D_UNIT
    D_ci = (math.exp(log_d - tq * se[0]) * _D_UNIT, math.exp(log_d + tq * se[0]) * _D_UNIT)
    if q_max is None:
        u = res.x[1]
        q_ci = (1.0 + math.exp(u - tq * se[1]), 1.0 + math.exp(u + tq * se[1]))
        q_se = (q_fit - 1.0) * float(se[1])
    else:
        q_ci, q_se = None, None
    return SwellingFit(
        D=D,
        q_max=float(q_fit),
        D_ci95=D_ci,
        q_max_ci95=q_ci,
        D_se=D * float(se[0]),
        q_max_se=q_se,
        fitted=fitted,
        r0=tuple(r0 for _, _, r0 in data_curves),
        rho_s=float(rho_s),
        rho_w=float(rho_w),
        rmse=math.sqrt(ssr / n) / _UM,
        n_points=int(n),
        dof=int(dof),
    )


def fit_swelling(t, r, rho_s, q_max=None, rho_w=RHO_WATER):
    """Fit thesis Eq. 4.4 to the radius ``r(t)`` of one particle.

    Parameters
    ----------
    t : (N,) array_like
        Times [s]; ``t = 0`` is the first analysed frame.
    r : (N,) array_like
        Radii [m] (``r_p``, or a semi-axis for :func:`fit_axes`); ``r0 = r(0)``.
    rho_s : float
        True density [kg/m^3].
    q_max : float, optional
        Fixed ``Q_max`` [-]; fitted if None.
    rho_w : float, optional
        Liquid density [kg/m^3].

    Returns
    -------
    SwellingFit

    Raises
    ------
    FitError
    """
    return fit_swelling_joint([(t, r)], rho_s, q_max=q_max, rho_w=rho_w)


def fit_axes(t, major_axis, minor_axis, rho_s, q_max=None, rho_w=RHO_WATER):
    """Fits along the semi-minor and semi-major axes (thesis Sec. 4.3.3, Fig. 4.9).

    Parameters
    ----------
    t : (N,) array_like
        Times [s].
    major_axis, minor_axis : (N,) array_like
        Full axis lengths of the equivalent ellipse [m]; the semi-axes are
        fitted with ``r0`` = the first-frame semi-axis.
    rho_s, q_max, rho_w
        As in :func:`fit_swelling`.

    Returns
    -------
    dict
        ``{"minor": SwellingFit, "major": SwellingFit}``.
    """
    return {
        "minor": fit_swelling(t, 0.5 * np.asarray(minor_axis, float), rho_s, q_max, rho_w),
        "major": fit_swelling(t, 0.5 * np.asarray(major_axis, float), rho_s, q_max, rho_w),
    }


@dataclass(frozen=True)
class ReplicateSummary:
    """Mean and sample standard deviation (``ddof = 1``; None for one replicate) over particles.

    Attributes
    ----------
    n : int
        Number of particles.
    D_mean, D_sd : float
        [m^2/s].
    q_max_mean, q_max_sd : float
        [-] (``q_max_sd`` is 0 when ``q_max`` was fixed).
    r0_mean, r0_sd : float
        Dry radius [m].
    delta_r_max_mean, delta_r_max_sd : float
        Swelling capacity [m].
    rmse_mean : float
        Mean RMSE [m].
    fitted : tuple of str
    """

    n: int
    D_mean: float
    D_sd: float | None
    q_max_mean: float
    q_max_sd: float | None
    r0_mean: float
    r0_sd: float | None
    delta_r_max_mean: float
    delta_r_max_sd: float | None
    rmse_mean: float
    fitted: tuple = field(default=("D",))

    def to_dict(self):
        """JSON-ready dictionary (SI units)."""
        out = asdict(self)
        out["fitted"] = list(self.fitted)
        return out


def replicate_summary(fits):
    """Replicate statistics of single-particle fits (one :class:`SwellingFit` per particle).

    Parameters
    ----------
    fits : sequence of SwellingFit
        Fits of one curve each.

    Returns
    -------
    ReplicateSummary
    """
    if len(fits) == 0:
        raise FitError("no fits to summarise")

    def stat(values):
        v = np.asarray(values, float)
        return float(v.mean()), (float(v.std(ddof=1)) if v.size > 1 else None)

    D = stat([f.D for f in fits])
    q = stat([f.q_max for f in fits])
    r0 = stat([f.r0[0] for f in fits])
    dr = stat([f.delta_r_max[0] for f in fits])
    fitted = tuple(sorted({p for f in fits for p in f.fitted}, key=("D", "q_max").index))
    return ReplicateSummary(
        n=len(fits),
        D_mean=D[0],
        D_sd=D[1],
        q_max_mean=q[0],
        q_max_sd=q[1],
        r0_mean=r0[0],
        r0_sd=r0[1],
        delta_r_max_mean=dr[0],
        delta_r_max_sd=dr[1],
        rmse_mean=float(np.mean([f.rmse for f in fits])),
        fitted=fitted,
    )


# --------------------------------------------------------------------------- material entry

ALLOWED_UNITS = {
    "m", "mm", "um",  # length
    "kg/m^3", "g/cm^3",  # density
    "m^2/s", "um^2/s",  # diffusivity
    "1",  # dimensionless
}  # fmt: skip
"""Units accepted by the project's parameter library (params/materials.toml)."""

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


@dataclass(frozen=True)
class Quantity:
    """One value of a material entry.

    Parameters
    ----------
    value : float
        The value in ``unit``.
    unit : str
        One of :data:`ALLOWED_UNITS`.
    source : str
        Where the value comes from (non-empty).
    sd : float, optional
        Standard deviation (>= 0) in ``unit``.
    note : str, optional
        Free text.
    """

    value: float
    unit: str
    source: str
    sd: float | None = None
    note: str | None = None

    def __post_init__(self):
        if not (isinstance(self.value, (int, float, np.floating, np.integer)) and np.isfinite(self.value)):
            raise ValueError(f"value must be a finite number, got {self.value!r}")
        if self.unit not in ALLOWED_UNITS:
            raise ValueError(f"unit {self.unit!r} not allowed; allowed: {sorted(ALLOWED_UNITS)}")
        if not (isinstance(self.source, str) and self.source.strip()):
            raise ValueError("source must be a non-empty string")
        if self.sd is not None and not (np.isfinite(self.sd) and self.sd >= 0):
            raise ValueError(f"sd must be a finite number >= 0, got {self.sd!r}")


def _toml_string(s):
    """TOML basic string with the required escapes."""
    out = []
    for ch in str(s):
        if ch == "\\":
            out.append("\\\\")
        elif ch == '"':
            out.append('\\"')
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_number(x):
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write non-finite number {x!r}")
    text = repr(x)  # shortest round-trip repr: '739.75', '1e-05', '3.0' are all valid TOML floats
    return text


def _toml_key(key):
    return key if _BARE_KEY.match(key) else _toml_string(key)


def material_toml(name, description, quantities):
    """A ``[material.NAME]`` table in the format of the project's parameter library.

    Parameters
    ----------
    name : str
        Entry name (quoted in the table header if not a bare TOML key).
    description : str
        Free-text description.
    quantities : dict of str to Quantity
        Values in order of writing, e.g. ``d50``, ``s50``, ``true_density``,
        ``q_max``, ``diffusivity``, ``delta_r_max``, ``rmse``.

    Returns
    -------
    str
        TOML text; readable with :mod:`tomllib`.
    """
    lines = [f"[material.{_toml_key(name)}]", f"description = {_toml_string(description)}"]
    for key, q in quantities.items():
        if not isinstance(q, Quantity):
            raise TypeError(f"{key}: expected a Quantity, got {type(q).__name__}")
        items = [f"value = {_toml_number(q.value)}"]
        if q.sd is not None:
            items.append(f"sd = {_toml_number(q.sd)}")
        items.append(f"unit = {_toml_string(q.unit)}")
        items.append(f"source = {_toml_string(q.source)}")
        if q.note:
            items.append(f"note = {_toml_string(q.note)}")
        lines.append(f"{_toml_key(key)} = {{ {', '.join(items)} }}")
    return "\n".join(lines) + "\n"


def characterised_material(
    fits,
    *,
    inputs,
    s50,
    rho_s_source,
    q_max_source=None,
    d50=None,
    d50_source=None,
    tool="swelling.characterise",
):
    """Quantities of a material entry from single-particle fits (thesis Tables 4.1-4.2).

    Parameters
    ----------
    fits : sequence of SwellingFit
        One fit of ``r_p(t)`` per particle (all with the same ``rho_s``).
    inputs : sequence of str
        Names of the input files (for the sources).
    s50 : float
        Mean circularity ``2 sqrt(pi A) / P`` of the first frames [-]
        (clipped to 1, with a note, if the digitised perimeter makes it larger).
    rho_s_source : str
        Where the true density came from.
    q_max_source : str, optional
        Where a fixed ``q_max`` came from (ignored if it was fitted).
    d50 : float, optional
        Known median diameter [m]; otherwise twice the mean fitted ``r0``.
    d50_source : str, optional
        Source of a known ``d50``.
    tool : str
        Name of the program, for the sources.

    Returns
    -------
    dict of str to Quantity
        ``d50`` [um], ``s50`` [1], ``true_density`` [kg/m^3], ``q_max`` [1],
        ``diffusivity`` [um^2/s], ``delta_r_max`` [um], ``rmse`` [um]; values
        are replicate means and ``sd`` the replicate standard deviations
        (for a single particle: the standard errors of its fit).
    """
    summary = replicate_summary(fits)
    n = summary.n
    files = ", ".join(str(x) for x in inputs)
    fitted_q = "q_max" in summary.fitted
    what = f"mean over {n} particles" if n > 1 else "single particle"
    spread = "sd over particles" if n > 1 else "sd = standard error of the fit"
    fit_src = f"{tool}: fit of Eq. 4.4 to r_p(t) from {files} ({what}; {spread})"
    out = {}
    if d50 is not None:
        out["d50"] = Quantity(float(d50) * 1e6, "um", d50_source or "given")
    else:
        out["d50"] = Quantity(
            2.0 * summary.r0_mean * 1e6,
            "um",
            f"{tool}: 2 x mean first-frame r_p over {n} particle(s) from {files}",
            sd=None if summary.r0_sd is None else 2.0 * summary.r0_sd * 1e6,
            note="not a size distribution median: the size of the characterised particle(s)",
        )
    s50 = float(s50)
    note = f"clipped from {s50:.4f} (digitised perimeter)" if s50 > 1.0 else None
    out["s50"] = Quantity(
        min(s50, 1.0), "1", f"{tool}: mean circularity 2 sqrt(pi A)/P of the first frames of {files}", note=note
    )
    out["true_density"] = Quantity(float(fits[0].rho_s), "kg/m^3", rho_s_source)
    if fitted_q:
        q_sd = summary.q_max_sd if n > 1 else fits[0].q_max_se
        out["q_max"] = Quantity(summary.q_max_mean, "1", fit_src, sd=q_sd)
    else:
        out["q_max"] = Quantity(summary.q_max_mean, "1", q_max_source or "given (fixed in the fit)")
    d_sd = summary.D_sd if n > 1 else fits[0].D_se
    out["diffusivity"] = Quantity(summary.D_mean / _D_UNIT, "um^2/s", fit_src, sd=d_sd / _D_UNIT)
    out["delta_r_max"] = Quantity(
        summary.delta_r_max_mean * 1e6,
        "um",
        f"{tool}: max_radius(r0, q_max, rho_s) - r0 of the fits ({what})",
        sd=None if summary.delta_r_max_sd is None else summary.delta_r_max_sd * 1e6,
    )
    out["rmse"] = Quantity(summary.rmse_mean * 1e6, "um", f"{tool}: RMSE of the fits ({what})")
    return out
