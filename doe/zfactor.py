"""The Carman-Kozeny correction factor ``z`` of a DoE point (Tables 6.4, 6.5; section 6.3.1).

Sources (``[z] source`` of a spec):

``calibrated``
    Table 6.4, only where a formulation of ``params/formulations.toml`` has the point's
    CCS content and a nominal porosity within 1 percentage point of ``eps0``.
``regression``
    Section 6.3.1 regressions only: pure PH101 ``z = 1.2293 eps^2.5896``; PH101/CCS the
    exponent method ``z = 1.2293 eps^b`` with ``b`` anchored at 15 % porosity on the linear
    ``z = 0.0097 - 0.0781 c_CCS``.
``auto`` (default, what the thesis's vDoE did)
    Table 6.4 where it applies, else Table 6.5 (the exponent method anchored at the
    *calibrated* z at 15 %) where it lists the point, else the same exponent method anchored
    at Table 6.4's z of the formulation, else ``regression``.
``given``
    One value for every point.
"""

from __future__ import annotations

import math

MATCH_PCT = 1.0
"""Porosity tolerance [percentage points] for using a tabulated z."""


def resolve(source: str, eps0: float, c_ccs: float, value: float | None = None) -> tuple[float, str]:
    """``z`` and a label of where it came from.

    Parameters
    ----------
    source : {"auto", "calibrated", "regression", "given"}
    eps0 : float
        Initial porosity [-].
    c_ccs : float
        CCS mass fraction [-].
    value : float, optional
        The value for ``source = "given"``.

    Returns
    -------
    (float, str)
        ``z`` [-] and its provenance (``"Table 6.4 PH101_CCS5"``, ``"Table 6.5 ..."``,
        ``"section 6.3.1 power law"``, ``"section 6.3.1 exponent method (linear z_CCS)"``,
        ``"exponent method on Table 6.4 PH101_CCS5"``, ``"given"``).

    Raises
    ------
    ValueError
        When the source has no value for the point.
    """
    import params
    from liquid import regressions as reg

    lp = params.load_liquid()
    r = lp.z_regression
    tol = MATCH_PCT / 100 + 1e-9
    if source == "given":
        if value is None:
            raise ValueError("z.source = 'given' needs z.value")
        return float(value), "given"

    forms = params.load_formulations()
    same = [f for f in forms.values() if abs(f.c_ccs - c_ccs) < 1e-9 and f.name in lp.z_calibrated]
    calibrated = [f for f in same if abs(f.porosity - eps0) <= tol]
    if source in ("calibrated", "auto") and calibrated:
        f = min(calibrated, key=lambda f: abs(f.porosity - eps0))
        return lp.z_calibrated[f.name].z, f"Table 6.4 {f.name}"
    if source == "calibrated":
        raise ValueError(f"Table 6.4 has no z for c_CCS = {100 * c_ccs:g} % at eps0 = {100 * eps0:g} %")

    if source == "auto":
        for n, e in lp.z_exponent_method.items():
            if abs(e.c_ccs - c_ccs) < 1e-9 and abs(e.eps0 - eps0) <= tol:
                return e.z, f"Table 6.5 {n}"
        anchor = [f for f in same if abs(f.porosity - r.reference_porosity) <= tol]
        if c_ccs > 0 and anchor:
            f = anchor[0]
            z = reg.z_exponent_method(eps0, lp.z_calibrated[f.name].z, r.ph101_prefactor, r.reference_porosity)
            return float(z), f"exponent method on Table 6.4 {f.name}"

    if c_ccs == 0:
        return float(reg.z_ph101(eps0, r.ph101_prefactor, r.ph101_exponent)), "section 6.3.1 power law"
    z_ref = float(reg.z_ccs(c_ccs, r.ccs_intercept, r.ccs_slope))
    z = float(reg.z_exponent_method(eps0, z_ref, r.ph101_prefactor, r.reference_porosity))
    if not (z > 0 and math.isfinite(z)):
        raise ValueError(f"the regressions give z = {z!r}")
    return z, "section 6.3.1 exponent method (linear z_CCS)"
