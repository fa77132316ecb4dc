"""Normalised time, normalised swelling, time of maximum, RMSE (Eq. 5.14)."""

import numpy as np
import pytest

from measures import curves


def test_normalised_time_eq_5_14():
    # PH101 D = 396.39 um^2/s, H0 = 1 mm: T* = t * 3.9639e-4 per second
    assert curves.normalised_time(10.0, 396.39e-12, 1e-3) == pytest.approx(3.9639e-3, rel=1e-12)
    with pytest.raises(ValueError):
        curves.normalised_time(1.0, 0.0, 1e-3)


def test_normalised_swelling_and_time_of_max():
    t = np.linspace(0, 10, 101)
    s = np.where(t < 6, t / 6, 1.0 - 0.05 * (t - 6))  # rises to a peak at t = 6, then decays
    n = curves.normalised_swelling(2e-6 * s)
    assert n.max() == pytest.approx(1.0) and curves.time_of_max(t, n) == pytest.approx(6.0)
    # a noisy plateau: rel_tol picks the first time within 1 % of the maximum
    plateau = np.minimum(t / 5, 1.0) + 0.004 * np.sin(37 * t) * (t > 5)
    assert curves.time_of_max(t, plateau, rel_tol=0.01) == pytest.approx(5.0, abs=0.11)
    assert curves.time_of_max(t, plateau) > 5.0
    with pytest.raises(ValueError):
        curves.normalised_swelling(np.zeros(5))
    with pytest.raises(ValueError):
        curves.time_of_max(t[::-1], s)


def test_rmse_and_regridded_rmse():
    a = np.array([0.0, 1.0, 2.0])
    assert curves.rmse(a, a + 0.5) == pytest.approx(0.5)
    t1, t2 = np.linspace(0, 1, 11), np.linspace(0, 1.5, 31)
    assert curves.rmse_on_grid(t1, 2 * t1, t2, 2 * t2) == pytest.approx(0.0, abs=1e-12)
    assert curves.rmse_on_grid(t1, 2 * t1, t2, 2 * t2 + 0.1) == pytest.approx(0.1)


def test_minmax_scale():
    assert np.allclose(curves.minmax_scale([0.56, 0.3, 0.15]), [1.0, 0.15 / 0.41, 0.0])
    with pytest.raises(ValueError):
        curves.minmax_scale([1.0, 1.0])


def test_thickness_swelling_adds_the_back_face_descent():
    front = np.array([2.0, 2.1, 2.15, 2.15])  # the front face stops rising ...
    back = np.array([1.0, 1.0, 0.98, 0.9])  # ... while the back face keeps moving down
    np.testing.assert_allclose(curves.thickness_swelling(front, back), [0.0, 0.1, 0.17, 0.25], rtol=1e-12, atol=1e-15)
    assert curves.time_of_max(np.arange(4.0), front - front[0]) == 2.0
    assert curves.time_of_max(np.arange(4.0), curves.thickness_swelling(front, back)) == 3.0
    with pytest.raises(ValueError, match="one shape"):
        curves.thickness_swelling([1.0, 2.0], [1.0])


def test_the_deepest_dip_below_the_first_value_and_when_the_series_came_back():
    t = np.arange(8.0)
    first, low, t_min, t_back = curves.deepest_dip(t, [10.0, 8.0, np.nan, 6.0, 7.0, 9.0, 10.5, 9.0])
    assert (first, low, t_min, t_back) == (10.0, 6.0, 3.0, 6.0)
    assert np.isnan(curves.deepest_dip(t[:3], [10.0, 9.0, 9.5])[3])  # never back
    first, low, t_min, t_back = curves.deepest_dip(t[:3], [1.0, 2.0, 3.0])  # never below its start
    assert (first, low, t_min) == (1.0, 1.0, 0.0) and np.isnan(t_back)
    assert all(np.isnan(curves.deepest_dip(t[:2], [np.nan, np.nan])))
    with pytest.raises(ValueError, match="same shape"):
        curves.deepest_dip(t, [1.0])
