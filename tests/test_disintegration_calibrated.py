"""The calibrated validation re-run's plan, table and trends (campaigns/disintegration_calibrated.py), without YADE."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import params
from campaigns import compaction_validation as cv
from campaigns import disintegration_calibrated as dc
from disintegration.config import DEFAULTS, RESUME_MAY_CHANGE


def test_every_run_has_one_configuration_on_its_calibrated_compact(tmp_path):
    plan = dc.disintegration_plan(tmp_path, compacts=tmp_path / "compacts")
    forms = params.load_formulations()
    assert len(plan) == 2 * len(forms) + len(cv.FULL_SCALE["calibrated"])
    compacts = cv.plan("calibrated")  # every state is a compaction of the calibrated set's plan
    for name, p in plan.items():
        assert all(k in DEFAULTS for k in p)  # declared disintegration parameters only
        assert Path(p["state"]).name in compacts and compacts[Path(p["state"]).name]["dem_params"] == "calibrated"
        assert p["out"] == str(tmp_path / name)
        # the same switches everywhere: the flow cell's holder, stopped on its signal; nothing per formulation
        # but a later end for a run extended from its checkpoint
        switches = {k: v for k, v in p.items() if k not in ("state", "out", "liquid_mode")}
        if name in dc.EXTENDED_END_TIME:
            extended = {k: v for k, v in dc.CONFIG.items() if k != "resume"}
            assert switches == dict(extended, end_time=dc.EXTENDED_END_TIME[name], extend=True)
        else:
            assert switches == dc.CONFIG
    reduced = [p for n, p in plan.items() if not n.endswith("_full")]
    assert sorted(p["liquid_mode"] for p in reduced) == sorted(list(dc.FRONTS) * len(forms))
    assert [n for n in plan if n.endswith("_full")] == [f"{f}_power_law_full" for f in cv.FULL_SCALE["calibrated"]]
    assert list(plan)[-len(cv.FULL_SCALE["calibrated"]) :] == [n for n in plan if n.endswith("_full")]  # hours: last


def test_an_extension_continues_a_finished_run_to_a_later_end_only(tmp_path):
    plan = dc.disintegration_plan(tmp_path, compacts=tmp_path / "compacts")
    assert set(dc.EXTENDED_END_TIME) <= set(plan)  # every extended run is a planned one
    for name, end in dc.EXTENDED_END_TIME.items():
        assert end > dc.END_TIME  # later than where the run stopped unconfirmed
        p = plan[name]
        assert p["extend"] is True and "resume" not in p and p["end_time"] == end  # resume: nothing to do
        # the parameters a finished run is matched on are the original run's but for the end (which may change
        # on extend), so the campaign reuses the extended run once it has finished
        original = dict(dc.CONFIG, state=p["state"], liquid_mode=p["liquid_mode"], out=p["out"])
        changed = {k for k in set(p) | set(original) if p.get(k) != original.get(k)}
        assert changed <= RESUME_MAY_CHANGE


def _run(tmp_path, name, t_peak, holder=True):
    t = np.linspace(0.0, 40.0, 401)
    s = 1e-4 * np.where(t < t_peak, t / t_peak, 1.0 - 0.1 * (t - t_peak) / 40.0)
    ts = {"time_s": t, "swelling_m": 0.5 * s, "thickness_swelling_m": s, "front_depth_m": np.minimum(t * 1e-4, 1e-3)}
    ts["wetted_fraction"] = np.minimum(t / 10.0, 1.0)
    if holder:
        ts["holder_signal_m"] = s
    out = tmp_path / name
    out.mkdir()
    pd.DataFrame(ts).to_csv(out / "timeseries.csv", index=False)
    return {
        "parameters": {"liquid_mode": "model", "holder": "front", "stop_rel_tol": 0.01, "stop_hold": 0.5},
        "results": {
            "h0_m": 1e-3,
            "stop_min_hold_s": 1.0,
            "diffusivity_for_t_star_m2_s": 1e-10,
            "eps0": 0.15,
            "particles": {"PH101": 900, "CCS": 100},
            "released_fraction_final": 0.001,
            "stop_reason": "holder signal maximum passed",
        },
        "compaction": {"formulation": name.split("_model")[0], "dem_params": "calibrated"},
        "dem_steps": 1000,
        "wall_s": 10.0,
        "git_commit": "0123456789abcdef",
    }


def test_the_table_has_a_row_per_run_and_measure_and_the_trends_come_from_it(tmp_path, monkeypatch):
    peaks = {"PH101_CCS2": 10.0, "PH101_CCS8": 20.0, "PH101_e10": 30.0, "PH101_e15": 20.0, "PH101_e22": 12.0}
    name = {f: dc.run_name(f, "model") for f in list(peaks) + ["PH101_CCS5"]}
    mans = {name[f]: _run(tmp_path, name[f], t) for f, t in peaks.items()}
    mans[name["PH101_CCS5"]] = _run(tmp_path, name["PH101_CCS5"], 15.0, holder=False)
    monkeypatch.setattr(dc, "finished", lambda p: mans.get(Path(p["out"]).name))
    df, missing = dc.table(tmp_path, dc.Record(tmp_path / "no_record.csv", "run"))  # not the committed table's rows
    # front face, thickness and holder signal of every finished run; no holder row for a run without its signal
    assert len(df) == 3 * len(peaks) + 2 and set(df[df.formulation == "PH101_CCS5"].measure) == {
        "front_face",
        "thickness",
    }
    assert set(missing) == set(dc.disintegration_plan(tmp_path)) - set(mans)
    today = pd.read_csv(dc.THESIS_CSV).columns.tolist()[: len(dc.DISINTEGRATION_COLUMNS)]
    assert list(df.columns[: len(today)]) == today == dc.DISINTEGRATION_COLUMNS  # today's columns first
    row = df[(df.formulation == "PH101_CCS8") & (df.measure == "holder")].iloc[0]
    assert row.dem_params == "calibrated" and row.holder == "front" and row.c_ccs_pct == 8.0 and row.confirmed
    assert row.t_max_s == pytest.approx(20.0, abs=0.2)
    lines = dc.trends(df, "calibrated", "holder")
    assert len(lines) == 2 and "expected: holds." in lines[0]  # 30 > 20 > 12 s; the power-law runs: none
    h = df[df.measure == "holder"].set_index("formulation")["t_star_max"]
    assert f"= {h['PH101_CCS8'] / h['PH101_CCS2']:.2f} " in lines[1] and 1.9 < h["PH101_CCS8"] / h["PH101_CCS2"] <= 2.0
    # the face the holder holds back: its values, but neither a verdict nor the thesis's ratio beside them
    held = dc.trends(df, "calibrated", "front_face")
    assert len(held) == 2 and all("so no trend" in line for line in held)
    assert not any("expected:" in line or "thesis: about 2" in line for line in held)


def test_the_thesis_parameter_rows_are_front_face_without_holder():
    th = dc.thesis_parameter_rows()
    assert len(th) and set(th["measure"]) == {"front_face"} and set(th["holder"]) == {"none"}
    assert set(th.loc[th.particles > 8000, "scale"]) == {1.0}


def test_the_ccs_ratio_at_thesis_scale_is_its_own_trend_line():
    import pandas as pd

    from campaigns import disintegration_calibrated as dc

    rows = [
        {
            "formulation": f,
            "liquid_mode": "power_law",
            "measure": "holder",
            "dem_params": "calibrated",
            "holder": "front",
            "confirmed": True,
            "scale": scale,
            "t_star_max": t,
        }
        for f, scale, t in (
            ("PH101_CCS2", 0.33, 0.007),
            ("PH101_CCS8", 0.33, 0.008),
            ("PH101_CCS2", 1.0, 0.002),
            ("PH101_CCS8", 1.0, 0.004),
        )
    ]
    df = pd.DataFrame(rows)
    (reduced,) = dc.trends(df, "calibrated", "holder")
    (full,) = dc.trends(df, "calibrated", "holder", full=True)
    assert "= 1.14" in reduced and "thesis scale" not in reduced
    assert "`calibrated`, holder, power_law, thesis scale: T*_max(CCS 8 %) / T*_max(CCS 2 %) = 2.00" in full
    # the size effect per formulation: thesis scale over reduced, on the same front and measure
    df.loc[3, "confirmed"] = False
    assert dc.size_lines(df) == [
        "- PH101_CCS2, holder, power_law: T*_max at thesis scale 0.002 over 0.007 at 0.33 of the counts = 0.29.",
        "- PH101_CCS8, holder, power_law: T*_max at thesis scale 0.004* over 0.008 at 0.33 of the counts = 0.50.",
    ]
    assert dc.size_lines(df[df["scale"] < 1]) == [] and dc.size_lines(df.assign(liquid_mode="model").iloc[2:]) == []


def test_names_in_prose():
    from campaigns.sections import and_list

    assert and_list(["a"]) == "a" and and_list(["a", "b"]) == "a and b" and and_list("abc") == "a, b and c"


def test_each_unconfirmed_maximum_is_listed_with_why():
    rows = [  # (run, measure, t_max_s, confirmed, stop_reason)
        ("a", "holder", 88.5, True, "holder signal maximum passed"),
        ("a", "thickness", 88.7, False, "holder signal maximum passed"),  # peaked after the holder signal
        ("a", "front_face", 1.5, True, "holder signal maximum passed"),
        ("b", "holder", 90.0, False, "end_time reached"),  # the run's own measure, at the run's end
        ("c", "holder", 10.0, True, "holder signal maximum passed"),
        ("c", "thickness", 9.0, True, "holder signal maximum passed"),
    ]
    df = pd.DataFrame(rows, columns=["run", "measure", "t_max_s", "confirmed", "stop_reason"])
    (line, blank) = dc.unconfirmed_text(df)
    assert blank == "" and line.count("(") == 2 and " c (" not in line
    assert "a (thickness: at 88.7 s, after the holder signal's 88.5 s, whose confirmation ended the run)" in line
    assert "b (holder: the run ended without it: end_time reached)" in line
    assert dc.unconfirmed_text(df[df.run == "c"]) == []


def test_the_thesis_scale_runs_come_last_with_the_ccs_pair_first(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(
        dc, "run_one", lambda tag, script, name, p, wd, threads, only, rec: calls.append((name, threads))
    )
    monkeypatch.setattr(dc, "finished", lambda p: None)
    monkeypatch.setattr(dc, "table", lambda wd: (pd.DataFrame(), list(dc.disintegration_plan(wd))))
    dc.run_all(tmp_path, jobs=1, threads=1)  # one at a time: the thesis-scale runs on 2 threads, in order
    full = [(n, t) for n, t in calls if n.endswith("_full")]
    assert [n for n, _ in calls[-len(full) :]] == [n for n, _ in full]  # after every reduced-scale run
    assert [n for n, _ in full] == [
        "PH101_CCS2_power_law_full",
        "PH101_CCS8_power_law_full",
        "PH101_e15_power_law_full",
    ]
    assert {t for _, t in full} == {2} and {t for n, t in calls if not n.endswith("_full")} == {1}
    calls.clear()
    dc.run_all(tmp_path, jobs=2, threads=1)  # two at a time: each on one thread
    assert len(calls) == len(dc.disintegration_plan(tmp_path)) and {t for _, t in calls} == {1}


def test_the_curves_are_resampled_from_the_folders_and_kept_from_the_record(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    done = {f: dc.run_name(f, "model") for f in ("PH101_CCS2", "PH101_CCS8")}
    mans = {n: _run(tmp_path, n, 10.0 if "CCS2" in n else 20.0) for n in done.values()}
    for n in mans:  # the t_star column of a real series: t D / H0^2
        ts = pd.read_csv(tmp_path / n / "timeseries.csv")
        ts.assign(t_star=ts["time_s"] * 1e-10 / 1e-6).to_csv(tmp_path / n / "timeseries.csv", index=False)
    monkeypatch.setattr(dc, "finished", lambda p: mans.get(Path(p["out"]).name))
    gone = dc.run_name("PH101_e15", "model")  # finished on another machine: its committed rows
    rec = tmp_path / "curves.csv"
    pd.DataFrame({"run": [gone] * 2, "t_s": [0.0, 1.0], "t_star": [0.0, 1e-4], "holder_signal_m": [0.0, 1e-6]}).to_csv(
        rec, index=False
    )
    cur = dc.curves(tmp_path, dc.Record(rec, "run"))
    assert list(cur.columns) == dc.CURVE_COLUMNS
    assert cur.groupby("run").size().to_dict() == {**{n: dc.CURVE_POINTS for n in mans}, gone: 2}
    one = cur[cur["run"] == done["PH101_CCS2"]]
    assert one["t_s"].iloc[0] == 0.0 and one["t_s"].iloc[-1] == 40.0  # the run's whole length
    k = 37  # between the series' points: linear in time (the holder signal rises as t / 10 s up to 10 s)
    # to the recorded precision: 0.1 nm of signal, and 0.1 ms of time at 10 um/s (0.5 nm)
    assert one["holder_signal_m"].iloc[k] == pytest.approx(1e-5 * one["t_s"].iloc[k], abs=1e-10 + 1e-5 * 5e-5)
    assert one["t_star"].iloc[k] == pytest.approx(1e-4 * one["t_s"].iloc[k], rel=1e-6)
    df, _ = dc.table(tmp_path, dc.Record(tmp_path / "no_record.csv", "run"))
    path = dc.plot(cur, df, tmp_path / "curves.png")
    assert path.exists() and dc.plot(cur.iloc[:0], df, tmp_path / "none.png") is None


def test_the_ccs_series_is_shown_in_order_of_content_with_each_step_and_whether_it_rises():
    rows = [
        {"formulation": f, "liquid_mode": front, "measure": "holder", "scale": 0.33, "t_star_max": t, "confirmed": c}
        for f, front, t, c in (
            ("PH101_CCS2", "power_law", 0.007, True),
            ("PH101_CCS5", "power_law", 0.0084, False),
            ("PH101_CCS8", "power_law", 0.0105, True),
            ("PH101_CCS2", "model", 0.007, True),
            ("PH101_CCS5", "model", 0.0068, True),
            ("PH101_CCS8", "model", 0.0042, True),
        )
    ]
    df = pd.DataFrame(rows)
    pl, model = dc.ccs_order_lines(df)
    band = "(a step within +-10 % counts as no order)."
    assert pl == (
        "- holder, power_law: T*_max PH101_CCS2 0.007, PH101_CCS5* 0.0084 (1.20x: longer), PH101_CCS8 0.0105 "
        f"(1.25x: longer): rises with every step of CCS {band}"
    )
    assert model.endswith(
        f"PH101_CCS5 0.0068 (0.97x: no order), PH101_CCS8 0.0042 (0.62x: shorter): does not rise "
        f"with every step of CCS {band}"
    )
    assert dc.ccs_order_lines(df.drop(index=1)) == [model]  # a front without all three: no line
    assert dc.ccs_order_lines(df.assign(scale=1.0)) == []  # the reduced scale's series only
