"""The speed scan's judgement (benchmarks/speed_scan.py) on made-up curves, without YADE."""

import numpy as np
import pandas as pd
import pytest

from benchmarks import speed_scan as ss
from benchmarks.end_to_end import BASELINE


def _series(scale=1.0, stretch=1.0):
    t = np.linspace(0.0, 30.0, 301)
    s = scale * (1.0 - np.exp(-t / (5.0 * stretch)))
    return pd.DataFrame({"time_s": t, "swelling_m": 1e-4 * s, "thickness_swelling_m": 2e-4 * s})


def test_identical_curves_have_no_error_and_a_scaled_one_the_same_shape():
    a = _series()
    fig = ss._curve_figures(a, a, {"t_star_max": 0.008}, {"t_star_max": 0.008})
    assert fig == pytest.approx(
        {"rmse_front_face": 0.0, "rmse_thickness": 0.0, "t_star_max_change_pct": 0.0, "t_max_thickness_change_pct": 0.0}
    )
    # the curves are normalised by their own maximum: a curve 10 % higher has the same shape
    fig = ss._curve_figures(a, _series(scale=1.1), {"t_star_max": 0.008}, {"t_star_max": 0.008})
    assert fig["rmse_front_face"] == pytest.approx(0.0, abs=1e-12)
    # a slower curve is later at its maximum and differs in shape
    fig = ss._curve_figures(a, _series(stretch=1.2), {"t_star_max": 0.008}, {"t_star_max": 0.0088})
    assert fig["t_max_thickness_change_pct"] > 5 and fig["rmse_thickness"] > 0.01
    assert fig["t_star_max_change_pct"] == pytest.approx(10.0)


def test_the_criteria_of_issue_19_are_two_percent_on_every_figure():
    ok = {
        "rmse_front_face": 0.019,
        "rmse_thickness": 0.01,
        "t_star_max_change_pct": -1.9,
        "t_max_thickness_change_pct": 1.0,
    }
    assert ss.within(ok)
    for key, bad in (("rmse_thickness", 0.021), ("t_star_max_change_pct", 2.1), ("t_max_thickness_change_pct", -2.5)):
        assert not ss.within(dict(ok, **{key: bad}))


def test_every_candidate_is_the_baseline_with_known_parameters():
    from disintegration.config import DEFAULTS

    for name, extra in ss.CANDIDATES.items():
        assert set(extra) <= set(DEFAULTS), name
        p = ss.disintegration_parameters("c", "o", extra)
        assert p["liquid_mode"] == "model" and p["stop"] == "max"
        assert p["vtk"] is False  # an output, not numerics: every run of the scan writes none
        for key, value in BASELINE["disintegration"].items():
            if value is not None and key != "vtk":
                assert p[key] == extra.get(key, value), (name, key)
