"""The end-to-end benchmark's plan (benchmarks/end_to_end.py): what it runs and compares, without running it."""

from benchmarks import end_to_end as e2e
from compaction.config import PARAMETERS as COMPACTION
from disintegration.config import PARAMETERS as DISINTEGRATION


def test_the_frozen_baseline_names_declared_parameters_with_valid_values():
    for stage, declared in (("compaction", COMPACTION), ("disintegration", DISINTEGRATION)):
        for key, value in e2e.BASELINE[stage].items():
            assert key in declared.params, key
            assert declared[key].check(key, value) == value  # a valid value of its declaration
        assert set(e2e.variant_parameters("default", stage)) == set(e2e.BASELINE[stage])


def test_stages_compare_both_variants_on_the_same_loose_fill_and_the_same_compact(tmp_path, monkeypatch):
    # a default whose disintegration numerics differ from the baseline's (as when they change)
    monkeypatch.setitem(e2e.BASELINE, "disintegration", dict(e2e.BASELINE["disintegration"], radius_step=0.005))
    plan = e2e.stages("PH101_CCS5", tmp_path, 2, ("baseline", "default"))
    names = [s[0] for s in plan]
    assert names == [
        "baseline/compact",
        "default/compact",
        "reduced/compact",
        "default/disintegrate",
        "reduced/disintegrate",
        "default/on_baseline_compact",
        "baseline/disintegrate",  # hours: last
    ]
    params = {s[0]: s[2] for s in plan}
    for v in ("baseline", "default"):  # same counts and seed: the same loose fill
        assert params[f"{v}/compact"]["scale"] == 1.0 and params[f"{v}/compact"]["seed"] == 1
    # the smaller tablet: the defaults' numerics, same seed, a third of the counts, swollen on its own compact
    small = params["reduced/compact"]
    assert small["scale"] == e2e.REDUCED_SCALE < 1 and small["seed"] == 1
    assert {k: small[k] for k in e2e.BASELINE["compaction"]} == e2e.variant_parameters("default", "compaction")
    assert params["reduced/disintegrate"]["state"] == str(tmp_path / "PH101_CCS5" / "reduced" / "compact")
    assert params["reduced/disintegrate"]["radius_step"] == params["default/disintegrate"]["radius_step"]
    assert params["default/on_baseline_compact"]["state"] == str(tmp_path / "PH101_CCS5" / "baseline" / "compact")
    assert params["default/disintegrate"]["state"] == str(tmp_path / "PH101_CCS5" / "default" / "compact")
    disintegrations = [s[2] for s in plan if s[1] == "disintegrate.py"]
    assert len(disintegrations) == 4 and all(
        p["liquid_mode"] == "model" and p["stop"] == "max" for p in disintegrations
    )


def test_a_section_without_runs_lists_them_as_pending():
    import pandas as pd

    text = e2e.section(pd.DataFrame(), [], ["PH101_CCS5/baseline/compact"], skipped_default=True)
    assert "Pending" in text and "`PH101_CCS5/baseline/compact`" in text and "not run" in text


def test_the_profile_says_where_the_wall_time_went():
    text = e2e.profile({"dem_wall_s": 80.0, "dem_steps": 800, "wall_cells_s": 10.0, "wall_measure_s": 12.0}, 100.0)
    assert text.startswith("100 s wall: DEM 80 s (80 %)") and "measure 12.0 s" in text and "cells 10.0 s" in text
    assert "10.0 DEM steps per DEM second" in text


def test_while_the_disintegration_numerics_are_the_baselines_the_repeat_on_the_baseline_compact_is_not_run(
    tmp_path, monkeypatch
):
    monkeypatch.setitem(e2e.BASELINE, "disintegration", e2e.variant_parameters("default", "disintegration"))
    assert e2e.same_disintegration_numerics()
    names = [s[0] for s in e2e.stages("PH101_CCS5", tmp_path, 2, ("baseline", "default"))]
    assert "default/on_baseline_compact" not in names and names[-1] == "baseline/disintegrate"


def test_the_budget_line_says_how_many_dem_steps_the_target_leaves_the_disintegration():
    import pandas as pd

    rows = pd.DataFrame(
        [
            {"formulation": "PH101_e15", "stage": "default/compact", "dem_steps": 7000, "wall_s": 300.0},
            {"formulation": "PH101_e15", "stage": "default/disintegrate", "dem_steps": 90000, "wall_s": 4500.0},
            {"formulation": "PH101_e15", "stage": "baseline/compact", "dem_steps": 12000, "wall_s": 500.0},
        ]
    )
    (line,) = e2e.budget_text(rows)  # the baseline has no disintegration yet: no line
    # 20 steps/s; 1200 - 300 = 900 s left = 18,000 steps against 90,000
    assert "20.0 DEM steps per second" in line and "900 s" in line and "18,000 DEM steps" in line
    assert line.endswith("5.0x fewer (or that much cheaper) steps needed.")
    quick = rows.assign(dem_steps=[7000, 10000, 12000], wall_s=[300.0, 400.0, 500.0])
    assert e2e.budget_text(quick)[0].endswith("met.")


def _stage(folder, kind, results, series=None):
    import json

    import pandas as pd

    folder.mkdir(parents=True)
    (folder / "manifest.json").write_text(json.dumps({"kind": kind, "results": results}))
    if series is not None:
        pd.DataFrame(series).to_csv(folder / "timeseries.csv", index=False)


def test_the_smaller_tablet_is_measured_against_thesis_scale_on_t_star(tmp_path):
    import numpy as np

    t = np.linspace(0.0, 1.0, 51)
    curve = np.sin(np.pi * t / 1.2)  # the same normalised curve, on T*
    for variant, amplitude, h0_factor, porosity in (("default", 30e-6, 1.0, 0.150), (e2e.REDUCED, 20e-6, 1.1, 0.152)):
        base = tmp_path / "PH101_e15" / variant
        _stage(base / "compact", "compaction", {"porosity_in_cylinder_final": porosity})
        series = {
            "time_s": t * h0_factor**2,  # a thicker tablet takes longer for the same T*
            "t_star": t,
            "swelling_m": amplitude * curve,
            "thickness_swelling_m": 2 * amplitude * curve,
        }
        results = {"t_star_max": 0.6, "t_star_max_thickness": 0.62, "released_fraction_final": 0.001}
        _stage(base / "disintegrate", "disintegration", results, series)
    a = e2e.scale_accuracy(tmp_path, "PH101_e15")
    assert a["rmse_swelling_m"] < 1e-12 and a["rmse_thickness_swelling_m"] < 1e-12  # compared on T*, normalised
    assert a["t_star_max_rel"] == 0 and abs(a["porosity_pp"] - 0.2) < 1e-9
    assert "within issue 19's accuracy figures" in e2e.scale_accuracy_text(a)
    assert e2e.scale_accuracy(tmp_path, "PH101_CCS5") is None  # nothing run: no figures


def test_a_bench_of_one_formulation_keeps_the_other_formulations_rows():
    import pandas as pd

    previous = pd.DataFrame(
        [
            {"formulation": "PH101_CCS5", "stage": "baseline/compact", "dem_steps": 12100},
            {"formulation": "PH101_e15", "stage": "baseline/compact", "dem_steps": 11000},
        ]
    )
    kept, notes = e2e.other_formulations(previous, ["PH101_e15"])
    assert kept == [{"formulation": "PH101_CCS5", "stage": "baseline/compact", "dem_steps": 12100}]
    assert notes == ["Not run this time, rows kept from the committed table: PH101_CCS5."]
    assert e2e.other_formulations(previous, ["PH101_e15", "PH101_CCS5"]) == ([], [])
    assert e2e.other_formulations(pd.DataFrame(), ["PH101_e15"]) == ([], [])


def test_the_accuracy_comparisons_round_trip_through_their_committed_table(tmp_path):
    import pandas as pd

    acc = [{"formulation": "PH101_e15", "rmse_swelling_m": 0.01, "rmse_thickness_swelling_m": 0.02}]
    acc[0].update(t_star_max_rel=0.03, porosity_pp=0.1)
    scale = [dict(acc[0], t_star_max_thickness_rel=0.4, released_pct=(0.0, 0.5))]
    path = tmp_path / "acc.csv"
    e2e.accuracy_rows(acc, scale).to_csv(path, index=False)
    table = pd.read_csv(path)
    assert e2e.recorded_accuracy(table, "PH101_e15", "default_vs_baseline") == acc[0]
    assert e2e.recorded_accuracy(table, "PH101_e15", "reduced_vs_thesis_scale") == scale[0]
    assert e2e.recorded_accuracy(table, "PH101_CCS5", "default_vs_baseline") is None
    assert e2e.recorded_accuracy(pd.DataFrame(), "PH101_e15", "default_vs_baseline") is None


def test_a_report_on_a_machine_without_the_run_folders_keeps_rows_profiles_and_comparisons(tmp_path, monkeypatch):
    import pandas as pd

    sections = tmp_path / "docs"
    sections.mkdir()
    for name, value in (
        ("SECTIONS", sections),
        ("PROFILES_CSV", sections / "p.csv"),
        ("ACCURACY_CSV", sections / "a.csv"),
    ):
        monkeypatch.setattr(e2e, name, value)
    written = {}
    monkeypatch.setattr(e2e, "write_section", lambda name, text: written.setdefault(name, text))
    stage = {"formulation": "PH101_e15", "stage": "default/disintegrate", "dem_steps": 103176, "wall_s": 3951.5}
    pd.DataFrame([stage]).to_csv(sections / "end_to_end.csv", index=False)
    profile = {"formulation": "PH101_e15", "stage": "default/disintegrate", "profile": "3951 s wall: DEM 3599 s"}
    pd.DataFrame([dict(profile, load_1min=1.85, finished=True)]).to_csv(e2e.PROFILES_CSV, index=False)
    scale = {"formulation": "PH101_e15", "rmse_swelling_m": 0.1059, "rmse_thickness_swelling_m": 0.0391}
    scale.update(t_star_max_rel=1.4303, t_star_max_thickness_rel=0.3766, porosity_pp=-0.04, released_pct=(0.0, 0.0))
    e2e.accuracy_rows([], [scale]).to_csv(e2e.ACCURACY_CSV, index=False)

    assert e2e.main(["--report-only", "--workdir", str(tmp_path / "no_runs"), "--formulation", "PH101_e15"]) == 0
    text = written["end_to_end"]
    assert "`PH101_e15/default/disintegrate`" in text.split("Kept from the committed table")[1]
    assert "PH101_e15, default/disintegrate: profile 3951 s wall: DEM 3599 s (kept from the committed table)." in text
    assert "front-face swelling 10.59 % RMSE on T*" in text and "T*_max +143.03 %" in text
    # what the report wrote back still holds them, for the next machine
    assert pd.read_csv(sections / "end_to_end.csv")["dem_steps"].tolist() == [103176]
    assert pd.read_csv(e2e.ACCURACY_CSV)["comparison"].tolist() == ["reduced_vs_thesis_scale"]
    assert pd.read_csv(e2e.PROFILES_CSV)["finished"].tolist() == [True]
