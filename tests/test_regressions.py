"""z regressions of section 6.3.1 against Tables 6.4 and 6.5."""

import math

import pytest

import liquid
import params


def half_unit(printed: float, decimals: int) -> float:
    return 0.5 * 10.0**-decimals


def test_ph101_power_law_regression_as_printed():
    lp = params.load_liquid()
    reg = lp.z_regression
    assert liquid.z_ph101(0.15, reg.ph101_prefactor, reg.ph101_exponent) == pytest.approx(1.2293 * 0.15**2.5896, rel=1e-14)
    # against the calibrated points of Table 6.4: small absolute residuals at 15 and 22 %;
    # at 10 % the printed power law gives 0.00316 against 0.00193 (a fit dominated by the
    # larger z values; see docs/validation.md). We check the residuals, not a loosened ratio.
    for name, eps in (("PH101_e15", 0.15), ("PH101_e22", 0.22)):
        z_fit = liquid.z_ph101(eps, reg.ph101_prefactor, reg.ph101_exponent)
        assert abs(z_fit - lp.z_calibrated[name].z) < 1e-3
    z10 = liquid.z_ph101(0.10, reg.ph101_prefactor, reg.ph101_exponent)
    assert abs(z10 - lp.z_calibrated["PH101_e10"].z) < 1.3e-3


def test_ccs_linear_regression_tracks_table_6_4():
    lp = params.load_liquid()
    for name, c in (("PH101_CCS2", 0.02), ("PH101_CCS5", 0.05), ("PH101_CCS8", 0.08)):
        z_fit = liquid.z_ccs(c, lp.z_regression.ccs_intercept, lp.z_regression.ccs_slope)
        assert z_fit == pytest.approx(lp.z_calibrated[name].z, abs=6e-4)
    with pytest.raises(ValueError):
        liquid.z_ccs(0.2)


def test_exponent_method_reproduces_table_6_5_z_from_its_b():
    """z(eps) = 1.2293 eps^b with Table 6.5's printed b gives its printed z.

    Tolerance: half a unit of z's last printed digit plus b's rounding (half a unit of
    its 4th decimal) propagated through eps^b (dz = z |ln eps| db).
    """
    lp = params.load_liquid()
    reg = lp.z_regression
    rows = list(lp.z_exponent_method.values())
    assert len(rows) == 6
    for row in rows:
        z = reg.ph101_prefactor * row.eps0**row.b
        tol = half_unit(row.z, 5) + z * abs(math.log(row.eps0)) * half_unit(row.b, 4)
        assert abs(z - row.z) <= tol
        assert abs(z - row.z) / row.z < 2e-3


@pytest.mark.parametrize("name, c", [("PH101_CCS2", 0.02), ("PH101_CCS8", 0.08)])
def test_exponent_method_b_from_table_6_4_z(name, c):
    """b solved from Table 6.4's z(15 %) matches Table 6.5 within the propagated rounding.

    z is printed to 3 significant digits (relative half-unit 0.5e-5 / z), so
    db = (0.5e-5 / z) / |ln 0.15|, plus half a unit of b's 4th decimal.
    """
    lp = params.load_liquid()
    reg = lp.z_regression
    z_ref = lp.z_calibrated[name].z
    b = liquid.exponent_for(z_ref, reg.ph101_prefactor, reg.reference_porosity)
    printed = next(r.b for r in lp.z_exponent_method.values() if round(r.c_ccs, 2) == c)
    db = (0.5e-5 / z_ref) / abs(math.log(reg.reference_porosity)) + half_unit(printed, 4)
    assert abs(b - printed) <= db
    for row in (r for r in lp.z_exponent_method.values() if round(r.c_ccs, 2) == c):
        z = liquid.z_exponent_method(row.eps0, z_ref, reg.ph101_prefactor, reg.reference_porosity)
        assert abs(z - row.z) / row.z < 1.5e-3


def test_tables_6_4_and_6_5_disagree_for_ccs5():
    """Table 6.5's b = 2.8773 for 5 % CCS implies z(15 %) = 0.005236, which Table 6.4 prints as 0.00522:
    the thesis's two tables are inconsistent beyond rounding for this row (recorded in docs/validation.md)."""
    lp = params.load_liquid()
    reg = lp.z_regression
    printed_b = next(r.b for r in lp.z_exponent_method.values() if round(r.c_ccs, 2) == 0.05)
    implied_z15 = reg.ph101_prefactor * reg.reference_porosity**printed_b
    assert round(implied_z15, 5) == 0.00524
    assert lp.z_calibrated["PH101_CCS5"].z == 0.00522


def test_exponent_method_is_consistent_at_the_reference_porosity():
    z = liquid.z_exponent_method(0.15, 0.00376)
    assert z == pytest.approx(0.00376, rel=1e-12)
    with pytest.raises(ValueError):
        liquid.exponent_for(0.0)
