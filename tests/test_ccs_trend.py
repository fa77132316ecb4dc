"""The disintegrant-trend decomposition's plan and its table (campaigns/ccs_trend.py), without YADE."""

import numpy as np
import pandas as pd
import pytest

from campaigns import ccs_trend as ct
from disintegration.config import DEFAULTS


def test_every_configuration_changes_only_its_own_switches_and_pairs_share_one_compact(tmp_path):
    runs = ct.disintegration_plan(tmp_path)
    comps = ct.compaction_plan(tmp_path)
    base = runs["base_PH101_CCS2"]
    for name, cfg in ct.CONFIGS.items():
        lo, hi = runs[f"{name}_PH101_CCS2"], runs[f"{name}_PH101_CCS8"]
        # the 2 % and 8 % runs of a configuration differ only in their compact, made at one scale, seed, set
        assert {k for k in lo if lo[k] != hi[k]} == {"state", "out"}
        c_lo, c_hi = (comps[p.rsplit("/", 1)[-1]] for p in (lo["state"], hi["state"]))
        assert {k for k in c_lo if c_lo[k] != c_hi[k]} == {"formulation", "out"}
        assert c_lo["scale"] == cfg.get("scale", ct.STUDY_SCALE) and c_lo["seed"] == ct.SEED
        assert c_lo["dem_params"] == cfg.get("dem_params", "thesis")
        small = c_lo["scale"] == ct.SMALL_SCALE  # its own die and box; the thesis's otherwise
        assert ("voxel_box_shrink_d50" in c_lo) == small and ("die_radius" in c_lo) == small
        # against the base: exactly the configuration's disintegration switches
        changed = {k for k in set(lo) | set(base) if lo.get(k) != base.get(k)} - {"state", "out"}
        assert changed == {k for k in cfg if k not in ct.COMPACT_KEYS and cfg[k] != base.get(k)}
        assert all(k in DEFAULTS for k in lo)  # every key is a declared disintegration parameter
    # the base is the code's defaults with the model front, stopped on the thickness (the front-face maximum first)
    assert {k: v for k, v in base.items() if k not in ("state", "out", "resume")} == {
        "liquid_mode": "model",
        "stop_measure": "thickness",
    }
    assert runs["power_law_PH101_CCS2"]["liquid_mode"] == "power_law"  # not the base again


def _series(t_peak, hold_to, n=400):
    t = np.linspace(0.0, hold_to, n)
    s = np.where(t < t_peak, t / t_peak, 1.0 - 0.1 * (t - t_peak) / hold_to)  # rises, then falls slowly
    return pd.DataFrame(
        {"time_s": t, "swelling_m": 1e-4 * s, "front_depth_m": np.minimum(t * 1e-4, 1e-3), "wetted_fraction": 1.0}
    )


@pytest.mark.parametrize("hold_to, confirmed", [(30.0, True), (12.0, False)])
def test_a_measure_is_confirmed_only_when_the_stop_rule_would_have_stopped_inside_the_run(hold_to, confirmed):
    ts = _series(10.0, hold_to)
    par = {"stop_rel_tol": 0.01, "stop_hold": 0.5}
    res = {"h0_m": 1e-3, "stop_min_hold_s": 1.0, "diffusivity_for_t_star_m2_s": 1e-10}
    m = ct.measure_maximum(ts, "front_face", par, res)
    assert m["confirmed"] is confirmed
    assert 9.5 < m["t_max_s"] <= 10.0 and m["t_star_max"] == pytest.approx(m["t_max_s"] * 1e-10 / 1e-6)
    assert m["swelling_max_um"] == pytest.approx(100.0, rel=1e-3)
    assert ct.measure_maximum(ts, "holder", par, res) is None  # a free tablet has no holder signal


def test_the_ratio_is_8_over_2_per_configuration_and_measure():
    rows = [
        dict(
            configuration="base",
            measure="front_face",
            formulation="PH101_CCS2",
            t_star_max=0.01,
            confirmed=True,
            wetted_at_t_max=1.0,
        ),
        dict(
            configuration="base",
            measure="front_face",
            formulation="PH101_CCS8",
            t_star_max=0.02,
            confirmed=False,
            wetted_at_t_max=0.7,
        ),
        dict(
            configuration="power_law",
            measure="front_face",
            formulation="PH101_CCS2",
            t_star_max=0.01,
            confirmed=True,
            wetted_at_t_max=1.0,
        ),
    ]
    r = ct.ratios(pd.DataFrame(rows))
    assert len(r) == 1  # a configuration with one formulation finished has no ratio yet
    assert r.iloc[0].ratio_8_to_2 == 2.0 and not r.iloc[0].both_confirmed


def _ratio_rows(values):
    """Ratio rows (:func:`campaigns.ccs_trend.ratios`'s columns) from {(configuration, measure): ratio}; a ratio
    given as (ratio, wetted) has the 8 % maximum reached with that wetted fraction."""
    rows = []
    for (c, m), v in values.items():
        ratio, wetted = v if isinstance(v, tuple) else (v, 1.0)
        rows.append(
            dict(
                configuration=c,
                measure=m,
                t_star_max_2pct=0.01,
                t_star_max_8pct=0.01 * ratio,
                ratio_8_to_2=ratio,
                both_confirmed=True,
                wetted_at_t_max_8pct=wetted,
            )
        )
    return pd.DataFrame(rows)


def test_each_ingredient_is_compared_with_its_own_reference_on_the_same_measure():
    r = _ratio_rows(
        {
            ("base", "front_face"): 0.8,
            ("base", "thickness"): 1.0,
            ("calibrated", "thickness"): 1.2,  # into the thesis's direction, short of 2
            ("holder_front", "front_face"): (0.4, 0.004),  # a transient: left out
            ("holder_front", "holder"): 1.6,  # compared with the base's front face
            ("small_quasistatic", "thickness"): 0.9,
            ("small_realtime", "thickness"): 1.05,  # against small_quasistatic, not the base
        }
    )
    e = ct.effects(r).set_index(["configuration", "measure"])
    assert ("holder_front", "front_face") not in e.index
    assert e.loc[("holder_front", "holder / front_face")].ratio_reference == 0.8
    assert e.loc[("holder_front", "holder / front_face")].verdict == "about 2"
    assert e.loc[("calibrated", "thickness")].verdict == "thesis's direction"
    assert e.loc[("calibrated", "thickness")].change == pytest.approx(0.2)
    sr = e.loc[("small_realtime", "thickness")]
    assert sr.reference == "small_quasistatic" and sr.ratio_reference == 0.9 and sr.verdict == "no"
    # small_quasistatic's reference (thesis_quasistatic) has not run: no row, rather than one against the base
    assert ("small_quasistatic", "thickness") not in e.index


def test_a_ratio_already_above_the_band_in_its_reference_is_no_new_direction():
    r = _ratio_rows({("small_quasistatic", "thickness"): 1.2, ("small_realtime", "thickness"): 1.3})
    assert ct.effects(r).iloc[0].verdict == "no"


@pytest.mark.parametrize(
    "realtime, missing, says, not_says",
    [
        (None, ["small_realtime_PH101_CCS8"], "its pair is the test of that", "Next hypotheses"),
        (1.0, [], "Next hypotheses", "Not measured yet"),
        (1.8, [], "The ingredient that turns the ratio to about 2: the scheme", "What to trust"),
    ],
)
def test_the_conclusion_names_the_ingredient_or_the_pending_test_or_the_next_hypothesis(
    realtime, missing, says, not_says
):
    values = {
        ("base", "thickness"): 1.0,
        ("thesis_quasistatic", "thickness"): 0.9,
        ("small_quasistatic", "thickness"): 0.95,
    }
    if realtime is not None:
        values[("small_realtime", "thickness")] = realtime
    text = ct.conclusion(_ratio_rows(values), missing)
    assert says in text and not_says not in text
    assert ("Not measured yet (runs pending): the scheme" in text) == bool(missing)
    assert "lies from 0.90 to" in text
    # the real-time test of the thesis's dynamic explanation is stated with its numbers once it has run
    assert ("tested with its real-time scheme on the small pair: thickness 0.95 ->" in text) == (realtime is not None)


def test_the_scheme_making_the_8_pct_tablet_faster_still_is_said_so():
    values = {("thesis_quasistatic", "thickness"): 0.9, ("small_quasistatic", "thickness"): 0.95}
    values[("small_realtime", "thickness")] = 0.82
    text = ct.conclusion(_ratio_rows(values), [])
    assert "thickness 0.95 -> 0.82, the 8 % tablet relatively faster in real time, not slower." in text


def test_the_size_table_gathers_every_quasi_static_model_front_pair_by_scale(tmp_path):
    r = _ratio_rows(
        {
            ("base", "thickness"): 1.0,
            ("small_quasistatic", "thickness"): 0.95,
            ("small_realtime", "thickness"): 0.8,  # another scheme: not a size row
            ("holder_front", "holder"): 1.2,  # another measure setup: not a size row
        }
    )
    thesis = pd.DataFrame(
        {
            "formulation": ["PH101_CCS2", "PH101_CCS8", "PH101_CCS8", "PH101_CCS2", "PH101_CCS2"],
            "liquid_mode": ["model", "model", "power_law", "model", "power_law"],
            "particles": [3575, 4008, 4008, 10344, 3575],  # the 4th at thesis scale: no partner there
            "t_star_max": [0.01, 0.004, 0.005, 0.003, 0.01],
            "t_max_s": [20.0, 10.0, 10.0, 7.0, 20.0],
            "t_max_thickness_s": [25.0, 15.0, 15.0, 14.0, 25.0],
            "thickness_max_confirmed": [True, False, False, False, True],
            "wetted_at_t_max": [1.0, 0.7, 0.7, 0.7, 0.3],  # the 2 % tablet's transient does not count, the 8 %'s does
        }
    )
    thesis.to_csv(tmp_path / "thesis.csv", index=False)
    calibrated = pd.DataFrame(
        {
            "formulation": ["PH101_CCS2", "PH101_CCS8"] * 2,
            "liquid_mode": "model",
            "measure": ["holder", "holder", "front_face", "front_face"],  # the held face: left out
            "t_star_max": [0.007, 0.008, 8e-5, 0.0026],
            "confirmed": True,
            "wetted_at_t_max": 1.0,
            "scale": 0.33,
        }
    )
    calibrated.to_csv(tmp_path / "calibrated.csv", index=False)
    t = ct.size_table(r, tmp_path / "thesis.csv", tmp_path / "calibrated.csv")
    got = {
        (row.campaign, row.front, row.measure): (row.scale, row.ratio_8_to_2, row.both_confirmed)
        for row in t.itertuples()
    }
    assert got == {
        ("ccs_trend base", "model", "thickness"): (0.1, 1.0, True),
        ("ccs_trend small_quasistatic", "model", "thickness"): (0.02, 0.95, True),
        ("validation (thesis parameters)", "model", "front_face"): (0.33, 0.4, True),
        # thickness T* = its time of maximum x the run's T*/t: 15 x 0.0004 / (25 x 0.0005) = 0.48, not confirmed
        ("validation (thesis parameters)", "model", "thickness"): (0.33, 0.48, False),
        ("validation (thesis parameters)", "power_law", "front_face"): (0.33, 0.5, True),
        ("validation (thesis parameters)", "power_law", "thickness"): (0.33, 0.6, False),
        ("part 2 (calibrated)", "model", "holder"): (0.33, pytest.approx(8 / 7, abs=1e-3), True),
    }
    text = ct.size_text(t)
    assert "thesis compacts: 0.95-0.95 at 0.02 of the counts, 0.40-0.60 at 0.33" in text
    assert "open above 0.33" in text
    at_full = pd.concat([t, t.iloc[:1].assign(scale=1.0, campaign="part 2 (calibrated)", ratio_8_to_2=1.3)])
    assert "at the thesis's counts 1.30-1.30 (part 2 (calibrated))." in ct.size_text(at_full)
    assert ct.size_text(t.iloc[:0]) == ""
    # the 8 % model-front run ran again to its thickness maximum: the rerun's confirmed T* replaces the lower bound
    reruns = tmp_path / "reruns.csv"
    pd.DataFrame(
        [{"formulation": "PH101_CCS8", "liquid_mode": "model", "particles": 4008, "t_star_max_thickness": 0.009}]
    ).to_csv(reruns, index=False)
    t2 = ct.size_table(r, tmp_path / "thesis.csv", tmp_path / "calibrated.csv", reruns)
    row = t2[(t2.campaign == "validation (thesis parameters)") & (t2.measure == "thickness") & (t2.front == "model")]
    # 0.009 against the 2 % run's 25 x 0.01 / 20 = 0.0125: 0.72 (the stopped run's lower bound gave 0.48), confirmed
    assert row[["ratio_8_to_2", "both_confirmed"]].values.tolist() == [[pytest.approx(0.72), True]]
    assert "thickness-stopped rerun" in row.iloc[0].switches
    other = t2[(t2.campaign == "validation (thesis parameters)") & (t2.front == "power_law")]
    assert other.set_index("measure").at["thickness", "both_confirmed"] == False  # noqa: E712 - no rerun of it


def _finished_model_run(folder, formulation, r_c, swelling, t, scheme="quasistatic"):
    """A finished run folder the campaign's tables read: a time series and a published manifest."""
    from runfolder.manifest import manifest, publish_manifest

    folder.mkdir(parents=True)
    pd.DataFrame({"time_s": t, "r_c_m": r_c, "thickness_swelling_m": swelling}).to_csv(
        folder / "timeseries.csv", index=False
    )
    par = {"liquid_mode": "model", "stop_measure": "thickness", "stop_rel_tol": 0.0, "scheme": scheme}
    man = manifest("disintegration", par, extra={"compaction": {"formulation": formulation}})
    man["results"] = {"particles": {"PH101": 100, "CCS": 8}}
    publish_manifest(folder, man)
    return dict(par, out=str(folder))


def test_the_pore_closure_table_reads_r_c_of_finished_model_runs_and_keeps_the_committed_rows(tmp_path):
    t = np.arange(0.0, 10.0, 0.5)
    dip = np.where(t < 0.9, 10e-6 * (1 - 0.3 * t), 10e-6)  # -27 % at 0.5 s, back at 1 s
    plan = {
        "x_PH101_CCS8": _finished_model_run(tmp_path / "x8", "PH101_CCS8", dip, np.minimum(t, 6.0), t),
        "x_PH101_CCS2": _finished_model_run(tmp_path / "x2", "PH101_CCS2", np.full(t.size, 8e-6), t, t),
        "pl_PH101_CCS2": {"liquid_mode": "power_law", "out": str(tmp_path / "none")},  # no pores: not in it
    }
    csv = tmp_path / "closure.csv"
    df = ct.pore_closure(plan, csv)
    assert list(df.run) == ["x_PH101_CCS8", "x_PH101_CCS2"]
    hi = df.set_index("run").loc["x_PH101_CCS8"]
    assert hi.r_c_initial_um == 10.0 and hi.r_c_min_change_pct == pytest.approx(-15.0)
    assert hi.t_r_c_min_s == 0.5 and hi.t_r_c_back_s == 1.0 and hi.t_max_s == 6.0
    text = ct.closure_text(df, csv)
    assert "the 8 % tablet's pores ahead of the front close more (-15 % at 0.5 s, back at its start at 1 s" in text
    assert "(+0 % at 0 s, never below its start)" in text  # the 2 % never fell
    # its folder gone, a run's row comes from the committed table; a run never recorded is not made up
    df.to_csv(csv, index=False)
    plan["x_PH101_CCS8"]["out"] = str(tmp_path / "gone")
    plan["x_PH101_CCS2"]["out"] = str(tmp_path / "gone_too")
    kept = ct.pore_closure(plan, csv)
    pd.testing.assert_frame_equal(kept, df, check_dtype=False)
    assert ct.pore_closure({"y_PH101_CCS8": dict(plan["x_PH101_CCS8"])}, csv).empty


def test_the_conclusion_says_whether_the_thesis_s_pore_closure_is_there_and_how_long_it_lasts():
    r = _ratio_rows({("base", "thickness"): 1.0, ("calibrated", "thickness"): 1.05})
    closure = pd.DataFrame(
        [
            dict(
                run="a_PH101_CCS8", formulation="PH101_CCS8", r_c_min_change_pct=-33.0, t_r_c_back_s=2.0, t_max_s=20.0
            ),
            dict(
                run="a_PH101_CCS2", formulation="PH101_CCS2", r_c_min_change_pct=-17.0, t_r_c_back_s=0.5, t_max_s=25.0
            ),
            dict(run="b_PH101_CCS8", formulation="PH101_CCS8", r_c_min_change_pct=-5.0, t_r_c_back_s=1.0, t_max_s=10.0),
        ]
    )
    text = ct.conclusion(r, [], closure)
    assert "is measured in 1 pair(s)" in text and "close more in 1 of them" in text  # b has no 2 % partner
    assert "by 10 % of the run's time to the maximum" in text
    closure.loc[1, "t_r_c_back_s"] = np.nan  # one never back: no claim that every fall is over
    assert "every fall is over" not in ct.conclusion(r, [], closure)
    assert "pore-closure" not in ct.conclusion(r, [])


def test_the_figure_shows_the_ratios_and_is_not_drawn_without_any(tmp_path):
    r = _ratio_rows({("base", "thickness"): 1.0, ("holder_front", "front_face"): (0.4, 0.004)})
    assert ct.plot(r, tmp_path / "a.png") == tmp_path / "a.png" and (tmp_path / "a.png").stat().st_size > 1000
    assert ct.plot(r[r.configuration == "holder_front"], tmp_path / "b.png") is None  # only a transient
    assert not (tmp_path / "b.png").exists()
