"""The validation and benchmark drivers' own logic (what they plan, reuse and compare), without YADE."""

import json
from pathlib import Path

import pandas as pd
import pytest

import params
from benchmarks import compaction as bench
from campaigns import validation
from compaction.config import validate
from measures import voxels


def test_disintegration_plan_covers_every_formulation_and_both_fronts(tmp_path):
    plan = validation.disintegration_plan(tmp_path / "comp", tmp_path / "dis")
    forms = params.load_formulations()
    assert len(plan) == 2 * len(forms) + 1
    for name in forms:
        for mode in ("power_law", "model"):
            p = plan[f"{name}_{mode}_scale{validation.COMPACTION_REDUCED_SCALE}"]
            assert p["liquid_mode"] == mode and p["resume"] is True
            assert Path(p["state"]) == tmp_path / "comp" / f"{name}_scale{validation.COMPACTION_REDUCED_SCALE}"
            assert Path(p["out"]).parent == tmp_path / "dis"
    assert plan["PH101_e15_power_law_full"]["state"] == str(tmp_path / "comp" / "PH101_e15_full")


def test_reduced_scale_keeps_at_least_3000_particles():
    from compaction import particle_counts

    dem, mats = params.load_dem(), params.load_materials()
    for name, form in params.load_formulations().items():
        r = {m: (dem.psd[m].dem_d50 if m in dem.psd else mats[m].d50) / 2 for m in form.components}
        counts = particle_counts(form.components, {m: mats[m].true_density for m in form.components}, r, form.porosity)
        assert sum(round(n * validation.COMPACTION_REDUCED_SCALE) for n in counts.values()) >= 3000, name


def test_wetted_porosity_comparison_averages_the_updates_with_both(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    pd.DataFrame(
        {
            "front_depth_m": [0.0, 1e-4, 2e-4, 3e-4],
            "eps_wetted_cells": [0.20, 0.15, float("nan"), 0.17],
            "porosity_voxel_wetted": [0.20, 0.25, 0.26, 0.23],
        }
    ).to_csv(run / "timeseries.csv", index=False)
    got = validation.wetted_porosity_comparison({"r": run, "missing": tmp_path / "nope"})
    assert list(got.run) == ["r"]
    row = got.iloc[0]
    assert row.updates_compared == 2  # the dry first row and the row without cells are left out
    assert row.cells_minus_voxel_pp_mean == pytest.approx(-8.0)
    assert row.cells_minus_voxel_pp_min == pytest.approx(-10.0) and row.cells_minus_voxel_pp_max == pytest.approx(-6.0)


def test_compaction_bench_reuses_only_a_thesis_run_with_the_same_parameters(tmp_path):
    job = dict(bench.PACKING, schedule="thesis", out=str(tmp_path / "thesis"), record_every=100000, check_every=500)
    out = tmp_path / "thesis"
    out.mkdir()
    params_ = validate(job).as_dict()
    params_.pop("load_inertial_number")  # a parameter added after the run: not compared
    (out / "manifest.json").write_text(json.dumps({"parameters": params_, "git_commit": "abc"}))
    assert bench.reusable(out, job) is not None
    params_["relax_max_steps"] = 20000
    (out / "manifest.json").write_text(json.dumps({"parameters": params_, "git_commit": "abc"}))
    assert bench.reusable(out, job) is None
    assert bench.reusable(tmp_path / "none", job) is None


def test_thesis_trends_report_what_holds_and_what_cannot_be_checked_yet():
    rows = [
        ("PH101_e10", "power_law", 0.02, "PH101_e10_power_law_scale0.33"),
        ("PH101_e15", "power_law", 0.01, "PH101_e15_power_law_scale0.33"),
        ("PH101_e22", "power_law", 0.012, "PH101_e22_power_law_scale0.33"),
        (
            "PH101_e15",
            "power_law",
            0.5,
            "PH101_e15_power_law_full",
        ),  # thesis scale: not part of the reduced-scale trends
        ("PH101_CCS2", "model", 0.01, "PH101_CCS2_model_scale0.33"),
        ("PH101_CCS8", "model", 0.025, "PH101_CCS8_model_scale0.33"),
    ]
    table = pd.DataFrame(rows, columns=["formulation", "liquid_mode", "t_star_max", "run"])
    table["stop_reason"] = ["end_time reached"] + ["swelling maximum passed"] * (len(rows) - 1)
    lines = validation.thesis_trends(table)
    assert any(
        "power_law: T*_max PH101_e10* 0.02 > PH101_e15 0.01 > PH101_e22 0.012" in t
        and "does NOT hold" in t
        and "* stopped at end_time" in t
        for t in lines
    )
    assert "model: porosity ordering of T*_max not checkable yet (0 of the three PH101 runs finished)." in lines
    assert "model: T*_max(CCS 8 %) / T*_max(CCS 2 %) = 2.50 (thesis: about 2)." in lines
    assert "power_law: CCS 8 % / 2 % ratio not checkable yet." in lines


def test_disintegration_scale_bench_measures_ratios_and_labels_the_projection(tmp_path):
    from benchmarks import disintegration_scale as dscale
    from disintegration.config import SCHEME_REVISION

    comp = tmp_path / "comp"
    for name in (f"PH101_e15_scale{validation.COMPACTION_REDUCED_SCALE}", "PH101_e15_full"):
        (comp / name).mkdir(parents=True)
        (comp / name / "manifest.json").write_text("{}")

    def window(name, n, steps, wall, rss):
        d = tmp_path / "bench" / name
        d.mkdir(parents=True)
        results = {
            "particles": {"PH101": n},
            "threads": 2,
            "updates": 10,
            "peak_rss_mb": rss,
            "scheme_revisions_all_segments": [SCHEME_REVISION["quasistatic"]],
        }
        man = {
            "parameters": {"end_time": 0.5},
            "results": results,
            "dem_steps": steps,
            "wall_s": wall,
            "git_commit": "abc",
        }
        (d / "manifest.json").write_text(json.dumps(man))

    window("reduced", 3000, 1000, 20.0, 300.0)
    window("full", 9000, 1500, 90.0, 600.0)
    ref = tmp_path / "val" / f"PH101_e15_power_law_scale{validation.COMPACTION_REDUCED_SCALE}"
    ref.mkdir(parents=True)
    (ref / "manifest.json").write_text(json.dumps({"dem_steps": 100000, "parameters": {"dt_safety": 0.45}}))
    df, ratios, proj = dscale.run(comp, tmp_path / "val", tmp_path / "bench", 0.5, 2, rerun=False)
    assert list(df["run"]) == ["reduced", "full"]
    assert (
        ratios["particles"] == 3.0
        and ratios["dem_steps"] == 1.5
        and ratios["wall_s"] == 4.5
        and ratios["peak_rss_mb"] == 2.0
    )
    # 1e5 reduced-scale steps x 1.5 at the full scale's 1500 / 90 steps per second
    assert proj["source"] == "reduced_run_scaled" and proj["projected_full_dem_steps"] == 150000
    assert proj["projected_full_wall_s"] == round(150000 / round(1500 / 90.0, 2))
    assert any(line.startswith("PROJECTION (not a measurement)") for line in dscale.summary_lines(df, ratios, proj))
    # once the thesis-scale validation run has finished, its own DEM steps replace the scaled ones
    full_run = tmp_path / "val" / "PH101_e15_power_law_full"
    full_run.mkdir(parents=True)
    (full_run / "manifest.json").write_text(
        json.dumps({"dem_steps": 120000, "wall_s": 9000.0, "parameters": {"dt_safety": 0.45}})
    )
    df, ratios, proj = dscale.run(comp, tmp_path / "val", tmp_path / "bench", 0.5, 2, rerun=False)
    assert proj["source"] == "full_run" and proj["projected_full_dem_steps"] == 120000 and proj["run_wall_s"] == 9000
    assert proj["projected_full_wall_s"] == round(120000 / round(1500 / 90.0, 2))
    assert proj["run_dem_steps_to_t_max"] is None  # no t_max_s, no time series
    assert any(
        "the thesis-scale validation run took 120000 DEM steps" in line
        for line in dscale.summary_lines(df, ratios, proj)
    )
    # with its time series the steps to the maximum are those of the first update at or after t_max
    (full_run / "manifest.json").write_text(
        json.dumps({"dem_steps": 120000, "wall_s": 9000.0, "parameters": {}, "results": {"t_max_s": 2.0}})
    )
    pd.DataFrame({"time_s": [0.0, 1.0, 1.999999999999, 3.0], "dem_steps": [1, 20000, 40000, 70000]}).to_csv(
        full_run / "timeseries.csv", index=False
    )
    df, ratios, proj = dscale.run(comp, tmp_path / "val", tmp_path / "bench", 0.5, 2, rerun=False)
    assert proj["run_dem_steps_to_t_max"] == 40000 and proj["projected_wall_to_t_max_s"] == round(
        40000 / round(1500 / 90.0, 2)
    )
    line = next(x for x in dscale.summary_lines(df, ratios, proj) if x.startswith("PROJECTION"))
    assert "40000 DEM steps when it reached T*_max and 120000 at its stop" in line
    assert f"{round(40000 / round(1500 / 90.0, 2)) / 60:.0f} min to T*_max (target < 45 min: would be met)" in line
    assert "min to the stop (same target < 45 min: NOT met)" in line
    # a measured run to t_max (--to-t-max), once there, is a row of its own and a MEASURED line
    d = tmp_path / "bench" / "full_to_t_max"
    d.mkdir(parents=True)
    results = {
        "particles": {"PH101": 9000},
        "threads": 2,
        "updates": 40,
        "peak_rss_mb": 650.0,
        "scheme_revisions_all_segments": [SCHEME_REVISION["quasistatic"]],
    }
    (d / "manifest.json").write_text(
        json.dumps(
            {
                "parameters": {"end_time": 2.0},
                "results": results,
                "dem_steps": 40000,
                "wall_s": 3000.0,
                "git_commit": "abc",
                "created_utc": "2026-12-14T03:00:00+00:00",
            }
        )
    )
    df, ratios, proj = dscale.run(comp, tmp_path / "val", tmp_path / "bench", 0.5, 2, rerun=False)
    assert list(df["run"]) == ["reduced", "full", "full_to_t_max"] and ratios["particles"] == 3.0
    line = next(x for x in dscale.summary_lines(df, ratios, proj) if x.startswith("MEASURED"))
    assert (
        "run to t = 2 s" in line
        and "40000 DEM steps, 50 min wall" in line
        and "(targets < 45 min: NOT met; < 2048 MB: met)" in line
    )


def test_progress_of_unfinished_runs_comes_from_their_newest_checkpoint(tmp_path):
    ck = tmp_path / "PH101_CCS2_power_law_scale0.33" / "checkpoint"
    ck.mkdir(parents=True)
    (ck / "driver.json").write_text("{}")
    (ck / "state.yade.gz").write_bytes(b"")
    pd.DataFrame(
        {
            "update": [0, 50],
            "time_s": [0.0, 3.25],
            "wetted_fraction": [0.0, 0.4],
            "swelling_m": [0.0, 42.0e-6],
            "dem_steps": [1, 9000],
        }
    ).to_csv(ck / "timeseries.csv", index=False)
    text = validation.progress_text(tmp_path, ["PH101_CCS2_power_law_scale0.33", "PH101_CCS8_model_scale0.33"])
    assert (
        "PH101_CCS2_power_law_scale0.33 at t = 3.25 s "
        "(update 50, 40 % wetted, front-face swelling 42.0 um, 9000 DEM steps)" in text
    )
    assert "CCS8" not in text  # no checkpoint: nothing to report
    assert validation.progress_text(tmp_path, []) == ""


def test_benches_rerun_runs_of_an_older_scheme_revision(tmp_path):
    """A finished or checkpointed run counts only if every segment used the current scheme revision."""
    from benchmarks.schemes import current_revision
    from disintegration.config import SCHEME_REVISION

    qs, rt = SCHEME_REVISION["quasistatic"], SCHEME_REVISION["realtime"]
    finished = tmp_path / "finished"
    finished.mkdir()
    man = finished / "manifest.json"
    man.write_text(json.dumps({"results": {"scheme_revision": qs, "scheme_revisions_all_segments": [qs]}}))
    assert current_revision(finished, {})  # default scheme: quasistatic
    man.write_text(json.dumps({"results": {"scheme_revision": qs, "scheme_revisions_all_segments": [qs - 1, qs]}}))
    assert not current_revision(finished, {})  # resumed across a revision
    man.write_text(json.dumps({"results": {}}))  # written before revisions were recorded
    assert current_revision(finished, {"scheme": "realtime"}) == (rt == 1)
    assert not current_revision(finished, {"scheme": "quasistatic"})

    unfinished = tmp_path / "unfinished"
    ck = unfinished / "checkpoint"
    ck.mkdir(parents=True)
    (ck / "state.yade.gz").write_bytes(b"")
    (ck / "driver.json").write_text(json.dumps({"scheme_revisions": [qs]}))
    assert current_revision(unfinished, {})
    (ck / "driver.json").write_text(json.dumps({}))
    assert not current_revision(unfinished, {})
    assert current_revision(tmp_path / "not_started", {})


def test_thickness_maximum_of_a_run_and_whether_it_is_confirmed(tmp_path):
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
    front = [2.0, 2.1, 2.2, 2.25, 2.25, 2.25, 2.25, 2.25, 2.25, 2.25, 2.25]
    back = [1.0, 1.0, 0.95, 0.9, 0.85, 0.85, 0.85, 0.85, 0.85, 0.85, 0.85]
    pd.DataFrame({"time_s": t, "front_probe_z_m": front, "back_probe_z_m": back}).to_csv(
        tmp_path / "timeseries.csv", index=False
    )
    t_max, h_max, confirmed = validation.thickness_maximum(tmp_path, 0.0)
    assert (t_max, confirmed) == (4.0, True) and h_max == pytest.approx(0.4)
    back[-1] = 0.5  # still thickening at the end
    pd.DataFrame({"time_s": t, "front_probe_z_m": front, "back_probe_z_m": back}).to_csv(
        tmp_path / "timeseries.csv", index=False
    )
    t_max, h_max, confirmed = validation.thickness_maximum(tmp_path, 0.0)
    assert (t_max, confirmed) == (10.0, False) and h_max == pytest.approx(0.75)


def test_rigid_drift_separates_the_tablet_moving_from_it_swelling(tmp_path):
    """Snapshots of a column that expands downward about its top (z' = z_top - 1.1 (z_top - z))
    and is shifted up by 5 um."""
    import numpy as np

    rng = np.random.default_rng(3)
    pos0 = rng.uniform(0.0, 1e-3, (200, 3))
    mass = rng.uniform(1.0, 3.0, 200)
    ztop = pos0[:, 2].max()
    pos1 = pos0.copy()
    pos1[:, 2] = ztop - 1.1 * (ztop - pos0[:, 2]) + 5e-6
    (tmp_path / "snapshots").mkdir()
    for k, p in enumerate((pos0, pos1)):
        np.savez(tmp_path / "snapshots" / f"snap_{k:04d}.npz", position_m=p, mass_kg=mass)
    pd.DataFrame(
        {"snapshot": [0, 1], "time_s": [0.0, 1.0], "file": [f"snapshots/snap_{k:04d}.npz" for k in (0, 1)]}
    ).to_csv(tmp_path / "snapshots" / "index.csv", index=False)
    d = validation.rigid_drift(tmp_path)
    zc0 = pos0[:, 2].mean()
    assert d["centroid_drift_um"] == pytest.approx(1e6 * abs(0.1 * (zc0 - ztop) + 5e-6), rel=1e-9)
    zm0 = np.sum(mass * pos0[:, 2]) / mass.sum()
    assert d["mass_centroid_drift_um"] == pytest.approx(1e6 * abs(0.1 * (zm0 - ztop) + 5e-6), rel=1e-9)
    assert d["top_rise_um"] == pytest.approx(5.0, rel=1e-6)
    assert d["bottom_drop_um"] == pytest.approx(1e6 * (0.1 * (ztop - pos0[:, 2].min()) - 5e-6), rel=1e-9)


def test_scale_text_sets_the_thesis_scale_run_beside_the_reduced_one():
    row = dict(
        particles=3400,
        t_star_max=0.008,
        t_max_s=18.6,
        swelling_max_um=98.0,
        wetted_at_t_max=1.0,
        thickness_swelling_max_um=196.0,
        thickness_max_confirmed=True,
        eps0_pct=12.5,
        scheme_revisions="1",
        dt_safety=0.3,
    )
    red = dict(row, run=f"PH101_e15_power_law_scale{validation.COMPACTION_REDUCED_SCALE}")
    full = dict(
        row,
        run="PH101_e15_power_law_full",
        particles=10344,
        t_star_max=0.0032,
        wetted_at_t_max=0.72,
        thickness_max_confirmed=False,
        eps0_pct=17.2,
    )
    text = validation.scale_text(pd.DataFrame([red, full]))
    assert "10344 against 3400 spheres, T*_max 0.0032 against 0.008" in text
    assert "72 % against 100 % wetted" in text and "(not confirmed against confirmed)" in text
    assert "porosity in the thesis's box is 17.2 % against 12.5 % (see the compaction section)" in text
    assert validation.scale_text(pd.DataFrame([red])) == ""  # no thesis-scale run yet: nothing to say


def test_box_corners_outside_the_tablet_and_eps0_inside_the_cylinder(tmp_path):
    import math

    # the box's share outside the cylinder against the closed form: square of half-width a, circle of radius R
    R, shrink = 1.01e-3, 2 * 79e-6
    a = R - shrink
    inside = math.pi * R**2 - 4 * (R**2 * math.acos(a / R) - a * math.sqrt(R**2 - a**2))
    exact = 1 - inside / (4 * a**2)
    assert voxels.voxel_box_corner_fraction(R, shrink) == pytest.approx(exact, abs=2e-3)
    assert voxels.voxel_box_corner_fraction(0.5e-3, shrink) == pytest.approx(0.0, abs=1e-12)  # a < R / sqrt(2): inside
    run = tmp_path / "run"
    run.mkdir()
    man = {
        "compaction": {"formulation": "PH101_e15"},
        "parameters": {"voxel_box_shrink_d50": 2.0},
        "results": {"eps0": 0.172},
    }
    (run / "manifest.json").write_text(json.dumps(man))
    pd.DataFrame({"time_s": [0.0], "tablet_radius_m": [R]}).to_csv(run / "timeseries.csv", index=False)
    f = voxels.voxel_box_corner_fraction(R, 2 * params.load_dem().psd["PH101"].dem_d50)
    assert validation.eps0_in_cylinder(run) == pytest.approx((0.172 - f) / (1 - f), rel=1e-12)
    assert validation.eps0_in_cylinder(tmp_path / "missing") is None


def test_compaction_scale_section_names_what_is_not_run_yet():
    from benchmarks import compaction_scale as cs

    df = pd.DataFrame(
        [
            {
                "formulation": "PH101_CCS8",
                "particles": 12145,
                "dem_steps": 12050,
                "wall_s": 624.5,
                "threads": 2,
                "porosity_voxel_pct": 18.58,
                "max_inertial_number": 0.0083,
                "under_15_min": True,
                "git_commit": "abc",
            }
        ]
    )
    line = cs.summary_line(df)
    assert line.startswith("target: each under 15 min; 1 of 1 run are; not run yet: ")
    assert "PH101_e15" in line and "PH101_CCS8" not in line.split("not run yet")[1]
    text = cs.section_text(df, line)
    assert text.startswith("## Compaction at thesis scale") and "| PH101_CCS8 | 12145 |" in text


def test_thickness_rerun_text_sets_the_8_pct_rerun_against_the_2_pct_thickness_maximum(tmp_path):
    reruns, workdir = tmp_path / "reruns", tmp_path / "val"
    (reruns / "r8").mkdir(parents=True)
    res = {
        "particles": {"PH101": 3000, "CCS": 1000},
        "thickness_swelling_max_m": 270e-6,
        "t_max_thickness_s": 22.9,
        "t_star_max_thickness": 0.0099,
        "swelling_max_m": 162e-6,
        "t_max_s": 16.4,
        "t_star_max": 0.0071,
    }
    man = {
        "compaction": {"formulation": "PH101_CCS8"},
        "parameters": {"stop_measure": "thickness", "liquid_mode": "model"},
        "results": res,
        "dem_steps": 425451,
        "wall_s": 4694.0,
    }
    (reruns / "r8" / "manifest.json").write_text(json.dumps(man))
    (workdir / "c2").mkdir(parents=True)
    (workdir / "c2" / "manifest.json").write_text(
        json.dumps({"results": {"diffusivity_for_t_star_m2_s": 4e-10, "h0_m": 1e-3}})
    )
    table = pd.DataFrame(
        [
            {
                "formulation": "PH101_CCS2",
                "liquid_mode": "model",
                "thickness_max_confirmed": True,
                "t_max_thickness_s": 25.0,
                "run": "c2",
            }
        ]
    )
    text = validation.thickness_rerun_text(workdir, table, reruns)
    assert text.startswith("Thickness-stopped reruns: PH101_CCS8 (model front, 4000 spheres")
    assert "thickness maximum 270 um at 22.9 s (T* 0.0099)" in text and "425,451 DEM steps, 78 min" in text
    assert f"= {0.0099 / (25.0 * 4e-10 / 1e-6):.2f} (thesis: about 2)" in text  # T* = t D / H0^2 of the 2 % run
    table.loc[0, "thickness_max_confirmed"] = False  # an unconfirmed 2 % maximum gives no ratio
    assert "thesis: about 2" not in validation.thickness_rerun_text(workdir, table, reruns)
    assert validation.thickness_rerun_text(workdir, table, tmp_path / "none") == ""
    # the same rerun as a row of the committed table the size table reads (it outlives the folder)
    (reruns / "r8" / "manifest.json").write_text(json.dumps(dict(man, git_commit="0123456789abcdef")))
    rows = validation.thickness_rerun_rows(reruns)
    assert rows.to_dict("records") == [
        {
            "formulation": "PH101_CCS8",
            "liquid_mode": "model",
            "particles": 4000,
            "t_max_thickness_s": 22.9,
            "t_star_max_thickness": 0.0099,
            "thickness_swelling_max_um": 270.0,
            "t_max_s": 16.4,
            "t_star_max": 0.0071,
            "swelling_max_um": 162.0,
            "dem_steps": 425451,
            "git_commit": "0123456789ab",
            "run": "r8",
        }
    ]
    assert validation.thickness_rerun_rows(tmp_path / "none").empty


def test_the_disintegration_section_is_refused_where_its_runs_folders_are_gone_and_nothing_is_written(tmp_path):
    from campaigns.plans import Record

    csv = tmp_path / "disintegration.csv"
    pd.DataFrame(
        [{"run": "PH101_e15_power_law_scale0.33", "formulation": "PH101_e15", "dem_steps": 134776, "t_max_s": 18.6}]
    ).to_csv(csv, index=False)
    before = csv.read_bytes()
    record = Record(csv, "run", measured="dem_steps")
    table, missing = validation.disintegration_runs(tmp_path / "comp", tmp_path / "dis", reuse_only=True, record=record)
    assert list(table["run"]) == ["PH101_e15_power_law_scale0.33"] and table.iloc[0]["dem_steps"] == 134776
    assert "PH101_e15_power_law_scale0.33" not in missing and "PH101_e10_model_scale0.33" in missing
    with pytest.raises(validation.SectionWouldLose, match="1 of the committed table's runs have no folder"):
        validation.disintegration_section(tmp_path / "comp", tmp_path / "dis", reuse_only=True, record=record)
    assert csv.read_bytes() == before


def test_the_compaction_section_is_refused_where_its_runs_folders_are_gone_and_nothing_is_written(tmp_path):
    from campaigns.sections import SECTIONS

    committed = SECTIONS / "compaction.csv"
    before = committed.read_bytes()
    with pytest.raises(validation.SectionWouldLose, match="of the committed table's compactions have no finished"):
        validation.compaction_section(tmp_path / "empty", reuse_only=True)
    assert committed.read_bytes() == before
