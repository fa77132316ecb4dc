"""z regressions of section 6.3.1 against Tables 6.4 and 6.5."""

import math

import pytest

import liquid
import params


def half_unit(printed: float, decimals: int) -> float:
    return 0.5 * 10.0**-decimals


def test_ph101_power_law_regression_as_printed():
    """z = 1.2293 eps^2.5896 (section 6.3.1), against values evaluated by hand, and its known misfit of Table 6.4.

    The printed power law does not pass through the calibrated points of Table 6.4: it gives
    0.00316 / 0.00904 / 0.02437 against 0.00193 / 0.00993 / 0.0242 at 10 / 15 / 22 % (a fit dominated
    by the larger z values; docs/validation.md). Those differences are data of the thesis, asserted as such
    to half a unit of the table's last printed digit, not as a tolerance that happens to pass.
    """
    lp = params.load_liquid()
    reg = lp.z_regression
    assert (reg.ph101_prefactor, reg.ph101_exponent) == (1.2293, 2.5896)
    by_hand = {
        0.10: 0.0031626991,
        0.15: 0.0090378225,
        0.22: 0.0243666405,
    }  # 1.2293 * eps ** 2.5896, evaluated separately
    for eps, z in by_hand.items():
        assert liquid.z_ph101(eps, reg.ph101_prefactor, reg.ph101_exponent) == pytest.approx(
            z, rel=1e-7
        )  # the hand values are given to 8 digits
    misfit = {"PH101_e10": (0.10, 0.0012327), "PH101_e15": (0.15, -0.0008922), "PH101_e22": (0.22, 0.0001666)}
    for name, (eps, d) in misfit.items():
        z_table = lp.z_calibrated[name].z
        assert liquid.z_ph101(eps, reg.ph101_prefactor, reg.ph101_exponent) - z_table == pytest.approx(
            d, abs=half_unit(z_table, 5) + 1e-7
        )


def test_ccs_linear_regression_as_printed():
    """z = 0.0097 - 0.0781 c_CCS (section 6.3.1) against hand arithmetic, and its known misfit of Table 6.4
    (0.008138 / 0.005795 / 0.003452 against 0.00801 / 0.00522 / 0.00376 at 2 / 5 / 8 %)."""
    lp = params.load_liquid()
    reg = lp.z_regression
    assert (reg.ccs_intercept, reg.ccs_slope) == (0.0097, -0.0781)
    for name, c, z_hand, d in (
        ("PH101_CCS2", 0.02, 0.008138, 0.000128),
        ("PH101_CCS5", 0.05, 0.005795, 0.000575),
        ("PH101_CCS8", 0.08, 0.003452, -0.000308),
    ):
        z_fit = liquid.z_ccs(c, reg.ccs_intercept, reg.ccs_slope)
        assert z_fit == pytest.approx(z_hand, abs=1e-12)
        assert z_fit - lp.z_calibrated[name].z == pytest.approx(d, abs=1e-12)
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
