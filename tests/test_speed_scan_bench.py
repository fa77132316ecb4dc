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


def _finished_run(folder, t_star_max, stretch=1.0):
    """A run folder as the scan reads it: a manifest and the time series."""
    import json

    folder.mkdir(parents=True)
    ts = _series(stretch=stretch).assign(dem_steps=np.arange(301) * 100)
    ts.to_csv(folder / "timeseries.csv", index=False)
    results = {"particles": {"a": 10}, "updates": 300, "t_max_s": 30.0, "released_fraction_final": 0.0}
    man = {"dem_steps": 30000, "wall_s": 10.0, "git_commit": "0123456789abcdef", "results": results}
    man["results"]["t_star_max"] = t_star_max
    (folder / "manifest.json").write_text(json.dumps(man))


def test_a_run_whose_folder_is_gone_keeps_its_committed_row_and_checks(tmp_path):
    # the committed tables of an earlier machine: a candidate's row and its convergence check
    rows = tmp_path / "speed_scan.csv"
    pd.DataFrame([{"run": "jump_x4", "dem_steps": 155326, "git_commit": "b38e5839cbea"}]).to_csv(rows, index=False)
    checks = tmp_path / "checks.csv"
    pd.DataFrame(
        [dict(run="jump_x4", check="relax_tol halved", rmse_front_face=0.006, within_5pct=True, git_commit="b38e")]
    ).to_csv(checks, index=False)
    # this machine has only the baseline's folder
    _finished_run(tmp_path / "runs" / "baseline", 0.008)
    record = ss.Record(rows, "run")
    table = ss.summarise(tmp_path / "runs", ["baseline", "jump_x4", "tol008"], record)
    assert list(table["run"]) == ["baseline", "jump_x4"]  # tol008: neither folder nor row, so pending
    assert table.set_index("run").at["jump_x4", "dem_steps"] == 155326
    assert table.set_index("run").at["baseline", "steps_ratio"] == 1.0
    assert record.used == ["jump_x4"] and "1 runs are kept" in record.text("runs")[0]
    found = ss.convergence_checks(tmp_path / "runs", ss.Record(checks, ("run", "check")))
    assert [(c["run"], c["check"], bool(c["within_5pct"])) for c in found] == [("jump_x4", "relax_tol halved", True)]


def test_a_convergence_check_is_measured_from_both_folders_when_they_are_there(tmp_path):
    _finished_run(tmp_path / "jump_x4", 0.008)
    _finished_run(tmp_path / "jump_x4_half_step", 0.0082, stretch=1.01)
    found = ss.convergence_checks(tmp_path, ss.Record(tmp_path / "absent.csv", ("run", "check")))
    assert len(found) == 1 and found[0]["check"] == "every macro-step bound halved"
    assert found[0]["t_star_max_change_pct"] == pytest.approx(2.5)
    assert 0 < found[0]["rmse_front_face"] < 0.05 and found[0]["within_5pct"]
    assert found[0]["git_commit"] == "0123456789ab"
    text = ss.section(pd.DataFrame([{"run": "jump_x4", "git_commit": "x"}]), 0.1, [], found, ["kept."])
    assert "kept." in text and "convergence check of jump_x4: every macro-step bound halved" in text
