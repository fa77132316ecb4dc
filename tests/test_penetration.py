"""Measured penetration curves (liquid/penetration.py): reading, the power-law fit, the z calibration."""

import math

import numpy as np
import pytest

import params
from liquid.front import FrontIntegrator
from liquid.penetration import calibrate_z, fit_power_law, read_curve
from params import ParameterError

WATER = params.load_liquid().water.values
LIQ = dict(surface_tension=WATER["surface_tension"], contact_angle=WATER["contact_angle"], viscosity=WATER["viscosity"])
PORES = dict(eps0=0.15, r_c=8e-6, r_p0=35e-6)


def model_curve(z, t_end=60.0, dt=0.05, closing=0.0):
    """The chapter-6 front (FrontIntegrator) at the compact's pore state while L <= 0.25 mm, then with the wetted
    porosity falling by ``closing`` per mm of depth (pores closing behind the front)."""
    front = FrontIntegrator(PORES["eps0"], PORES["r_p0"], z, **LIQ)
    t, depth = [], []
    while front.time < t_end:
        eps = PORES["eps0"] if front.depth <= 0.25e-3 else max(PORES["eps0"] - closing * front.depth / 1e-3, 0.02)
        front.step(dt, PORES["r_c"], eps)
        t.append(front.time)
        depth.append(front.depth)
    return np.array(t), np.array(depth)


@pytest.mark.parametrize("z_true", [0.0011, 0.0049, 0.0221])
def test_the_calibration_recovers_the_z_of_a_curve_the_model_produced(z_true):
    t, depth = model_curve(z_true, closing=0.05)
    fit = calibrate_z(t, depth, **PORES, **LIQ)
    assert fit.z == pytest.approx(z_true, rel=1e-9)
    assert fit.z_interval[0] <= z_true * (1 + 1e-9) and z_true <= fit.z_interval[1] * (1 + 1e-9)
    assert fit.rmse_window_m < 1e-12
    assert fit.points_in_window >= 2 and fit.window_depth_m == 0.25e-3
    # beyond the window the pores close: the fitted model runs ahead of the curve there, and says by how much
    assert fit.rmse_whole_m > 1e-6 and 0 < fit.rmse_whole_relative < 1


def test_with_noise_the_calibration_interval_covers_the_true_z():
    z_true = 0.0049
    t, depth = model_curve(z_true, t_end=5.0, dt=0.005)
    rng = np.random.default_rng(3)
    covered = []
    for _ in range(200):
        noisy = depth + rng.normal(0.0, 5e-6, depth.size)
        lo, hi = calibrate_z(t, noisy, **PORES, **LIQ).z_interval
        covered.append(lo <= z_true <= hi)
    assert 0.90 <= np.mean(covered) <= 0.99  # a 95 % interval


def test_the_power_law_fit_recovers_a_and_b_within_its_interval():
    a_true, b_true = 0.1359e-3, 0.8279  # Table 5.6, PH101 + 5 % CCS, SI
    t = np.linspace(1.0, 60.0, 40)
    rng = np.random.default_rng(7)
    hits = {"a": [], "b": []}
    for k in range(200):
        noisy = a_true * t**b_true + rng.normal(0.0, 20e-6, t.size)
        fit = fit_power_law(t, noisy)
        if k == 0:
            assert fit.a == pytest.approx(a_true, rel=0.1) and fit.b == pytest.approx(b_true, rel=0.05)
        hits["a"].append(fit.a_interval[0] <= a_true <= fit.a_interval[1])
        hits["b"].append(fit.b_interval[0] <= b_true <= fit.b_interval[1])
    assert 0.90 <= np.mean(hits["a"]) <= 0.99 and 0.90 <= np.mean(hits["b"]) <= 0.99
    exact = fit_power_law(t, a_true * t**b_true)
    assert exact.a == pytest.approx(a_true, rel=1e-6) and exact.b == pytest.approx(b_true, rel=1e-6)


def test_a_curve_is_read_in_si_from_the_units_of_its_header(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("time_min,depth_mm\n0,0\n0.5,0.1\n1,0.15\n2,0.2\n")
    t, depth = read_curve(p)
    np.testing.assert_allclose(t, [30.0, 60.0, 120.0])
    np.testing.assert_allclose(depth, [1e-4, 1.5e-4, 2e-4])


@pytest.mark.parametrize(
    "text, match",
    [
        ("time,depth\n1,0.1\n2,0.2\n3,0.3\n", "no unambiguous time and depth with units"),
        ("time_s,depth_mm,depth_um\n1,0.1,100\n2,0.2,200\n3,0.3,300\n", "no unambiguous"),
        ("time_s,depth_mm\n1,0.1\n3,0.2\n2,0.3\n", r"time_s, row 4: 2\.0 after 3\.0: times not strictly increasing"),
        ("time_s,depth_mm\n1,0.1\n2,0.3\n3,0.2\n", r"depth_mm, row 4.*depth decreases"),
        ("time_s,depth_mm\n1,0.1\n2,-0.2\n3,0.3\n", r"depth_mm, row 3.*not a finite number >= 0"),
        ("time_s,depth_mm\n1,0.1\n2,abc\n3,0.3\n", r"depth_mm, row 3: 'abc'"),
        ("time_s,depth_mm\n0,0\n1,0.1\n2,0.2\n", "2 points after t = 0; allowed: at least 3"),
        ("time_s,depth_mm\n0,0.1\n1,0.2\n2,0.3\n3,0.4\n", "at t = 0 is not 0"),
        ("", "cannot read the penetration curve"),
    ],
)
def test_a_curve_it_cannot_read_unambiguously_is_one_error_naming_file_column_and_row(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ParameterError, match=match) as exc:
        read_curve(p)
    assert str(p) in str(exc.value)


def test_the_calibration_needs_points_inside_its_window():
    with pytest.raises(ValueError, match="calibration window needs at least 2"):
        calibrate_z([10.0, 20.0], [0.3e-3, 0.4e-3], **PORES, **LIQ)
    assert math.isfinite(calibrate_z([1.0, 2.0], [0.1e-3, 0.14e-3], **PORES, **LIQ).z)
