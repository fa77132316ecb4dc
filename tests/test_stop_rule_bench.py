"""benchmarks/stop_rule.py replays stop-rule variants over finished runs and keeps the committed rows of runs
whose folders are gone."""

import numpy as np
import pandas as pd

from benchmarks import stop_rule
from campaigns.plans import Record
from runfolder.manifest import manifest, publish_manifest


def _finished(folder, t_peak=10.0, t_end=16.0):
    folder.mkdir(parents=True)
    t = np.arange(0.0, t_end + 1e-9, 0.5)
    s = np.where(t <= t_peak, t, t_peak - 0.1 * (t - t_peak))
    pd.DataFrame(
        {
            "time_s": t,
            "swelling_m": 1e-6 * s,
            "front_depth_m": np.minimum(1e-4 * t, 1e-3),
            "wetted_fraction": 1.0,
            "dem_steps": (100 * t).astype(int),
            "wall_s": 2.0 * t,
        }
    ).to_csv(folder / "timeseries.csv", index=False)
    par = {"stop": "max", "stop_rel_tol": 0.0, "stop_measure": "front_face"}
    man = manifest("disintegration", par, dem_steps=int(100 * t_end), wall_s=2.0 * t_end)
    man["results"] = {"h0_m": 1e-3, "t_max_s": t_peak, "stop_min_hold_s": 0.0, "particles": {"PH101": 50}}
    publish_manifest(folder, man)


def test_every_variant_is_replayed_on_the_finished_runs_and_the_committed_rows_of_gone_ones_are_kept(tmp_path):
    root = tmp_path / "runs"
    _finished(root / "a")
    (tmp_path / "elsewhere").mkdir()
    _finished(tmp_path / "elsewhere" / "b", t_peak=8.0)
    (root / "linked").symlink_to(tmp_path / "elsewhere", target_is_directory=True)  # a campaign's runs elsewhere
    assert [p.name for p in stop_rule.finished_runs(root)] == ["a", "b"]
    csv = tmp_path / "stop_rule.csv"
    pd.DataFrame([{"run": "runs/gone", "particles": 10, "variant": "current", "stopped": True}]).to_csv(
        csv, index=False
    )
    record = Record(csv, ("run", "variant"), measured="variant")
    df = stop_rule.table(root, 0.02, record)
    assert df.iloc[0]["run"] == "runs/gone" and record.used == [("runs/gone", "current")]
    a = df[df["run"].str.endswith("a")].set_index("variant")
    assert set(a.index) == set(stop_rule.VARIANTS)
    # the current rule: hold 0.5 t_max after the maximum at 10 s, so 15 s, with the run's own maximum
    assert a.loc["current", "stop_time_s"] == 15.0 and a.loc["current", "same_maximum"]
    assert a.loc["current", "dem_steps_share"] == round(1500 / 1600, 3)
    assert a.loc["hold_0.1", "stop_time_s"] == 11.0
    text = stop_rule.section(df, 0.02, record)
    assert "1 runs' variant rows are kept from the committed table" in text
