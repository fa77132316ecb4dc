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
        "default/disintegrate",
        "default/on_baseline_compact",
        "baseline/disintegrate",  # hours: last
    ]
    params = {s[0]: s[2] for s in plan}
    for v in ("baseline", "default"):  # same counts and seed: the same loose fill
        assert params[f"{v}/compact"]["scale"] == 1.0 and params[f"{v}/compact"]["seed"] == 1
    assert params["default/on_baseline_compact"]["state"] == str(tmp_path / "PH101_CCS5" / "baseline" / "compact")
    assert params["default/disintegrate"]["state"] == str(tmp_path / "PH101_CCS5" / "default" / "compact")
    disintegrations = [s[2] for s in plan if s[1] == "disintegrate.py"]
    assert len(disintegrations) == 3 and all(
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
