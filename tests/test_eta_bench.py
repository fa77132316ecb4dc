"""benchmarks/eta_accuracy.py reads the progress lines back and compares each ETA with the time really left."""

import pytest

from benchmarks.eta_accuracy import log_rows, parse_eta, run_rows
from runfolder.progress import ProgressLog, format_duration


@pytest.mark.parametrize("seconds", [0.0, 125.0, 3599.0, 7500.0])
def test_an_eta_reads_back_as_it_was_printed(seconds):
    assert parse_eta(format_duration(seconds).strip().removesuffix(" s").strip()) == pytest.approx(seconds, abs=0.5)


def test_each_mark_compares_the_printed_eta_with_the_wall_time_still_to_go(tmp_path):
    clock = iter(float(t) for t in range(0, 1000))
    log = ProgressLog(tmp_path / "log.txt", clock=lambda: next(clock), echo=False)
    for k in range(1, 101):  # 1 s per percent, the ETA always says 50 s
        log(f"step {k}", k / 100, eta_s=50.0)
    log.close()
    df = log_rows(tmp_path / "log.txt")
    assert len(df) == 100 and df.eta_s.eq(50.0).all()
    rows = run_rows(tmp_path, {"kind": "disintegration"})
    by_mark = {r["mark_pct"]: r for r in rows}
    assert set(by_mark) == {10, 25, 50, 75, 90}
    left = df.wall_s.iloc[-1] - df.wall_s.iloc[49]  # from the 50 % line to the last one
    assert by_mark[50]["actual_remaining_s"] == pytest.approx(left) and by_mark[50]["eta_over_actual"] == pytest.approx(
        50.0 / left, rel=1e-3
    )


def test_the_table_keeps_the_committed_rows_of_runs_whose_folders_are_gone(tmp_path):
    import pandas as pd

    from benchmarks.eta_accuracy import COLUMNS, table
    from campaigns.plans import Record
    from runfolder.manifest import manifest, publish_manifest

    run = tmp_path / "runs" / "elsewhere" / "a"  # reached through a link, as a campaign's runs in another checkout
    run.mkdir(parents=True)
    clock = iter(float(t) for t in range(0, 1000))
    log = ProgressLog(run / "log.txt", clock=lambda: next(clock), echo=False)
    for k in range(1, 101):
        log(f"step {k}", k / 100, eta_s=50.0)
    log.close()
    publish_manifest(run, dict(manifest("compaction", {}, commit="abc123"), results={}))
    (tmp_path / "root").mkdir()
    (tmp_path / "root" / "linked").symlink_to(run.parent, target_is_directory=True)
    csv = tmp_path / "eta.csv"
    pd.DataFrame([dict(run="runs/gone", kind="compaction", mark_pct=10, eta_over_actual=2.0)]).to_csv(csv, index=False)
    record = Record(csv, ("run", "mark_pct"), measured="eta_over_actual")
    df = table(tmp_path / "root", record)
    assert list(df.columns) == COLUMNS and df.iloc[0]["run"] == "runs/gone" and record.used == [("runs/gone", 10)]
    mine = df[df["run"] != "runs/gone"]
    assert len(mine) == 5 and (mine["git_commit"] == "abc123").all()


def test_the_break_up_replay_compares_end_time_with_the_fragment_estimate_on_a_finished_series(tmp_path):
    import numpy as np
    import pandas as pd

    from benchmarks.eta_accuracy import break_up_replay, replay_text
    from runfolder.manifest import manifest, publish_manifest

    run = tmp_path / "runs" / "b"
    run.mkdir(parents=True)
    t = np.arange(0.0, 20.01, 0.5)
    largest = np.clip(1.0 - 0.1 * np.maximum(t - 10.0, 0.0), 0.0, 1.0)  # breaks from 10 s, below 0.1 at 19 s
    (run / "log.txt").write_text("")
    pd.DataFrame({"time_s": t, "largest_fragment_mass_fraction": largest}).to_csv(run / "timeseries.csv", index=False)
    par = {"stop": "disintegrated", "end_time": 90.0, "disintegrated_below": 0.1}
    publish_manifest(run, dict(manifest("disintegration", par), results={}))
    df = break_up_replay(tmp_path / "runs").set_index("mark_pct")
    assert list(df.index) == [25, 50, 75, 90]
    # at 75 % (15 s) the fall of 0.1 per s has 0.4 to go: 19 s predicted, 5 s left of the series' 20 s
    assert df.loc[75, "estimate_over_actual"] == pytest.approx(4.0 / 5.0)
    assert df.loc[75, "end_time_over_actual"] == pytest.approx(75.0 / 5.0)
    assert df.loc[25, "estimate_over_actual"] == df.loc[25, "end_time_over_actual"]  # nothing broken yet
    assert "at 25 %: " in replay_text(df.reset_index()) and replay_text(df.iloc[:0]) == ""


def test_the_max_replay_counts_the_short_steps_until_the_front_is_through(tmp_path):
    import numpy as np
    import pandas as pd

    from benchmarks.eta_accuracy import max_replay, max_replay_text
    from runfolder.manifest import manifest, publish_manifest

    run = tmp_path / "runs" / "m"
    run.mkdir(parents=True)
    # the front at 0.1 mm/s; the tablet swells from 1 to 1.2 mm over 12 s, so the front reaches the dry height at
    # 10 s and has wetted everything at 12 s; 0.01 s steps until then, 0.1 s after, to the stop at 30 s; 1 s of
    # wall per update
    t = np.concatenate([np.arange(0.0, 12.0, 0.01), np.arange(12.0, 30.0 + 1e-9, 0.1)])
    depth = 1e-4 * t
    height = 1e-3 * (1.0 + 0.2 * np.minimum(t / 12.0, 1.0))
    swelling = 1e-6 * np.minimum(t, 20.0)  # rising to 20 s, flat after: t_max 20 s, the stop at 1.5 t_max
    ts = pd.DataFrame(
        {
            "time_s": t,
            "wall_s": np.arange(t.size, dtype=float),
            "front_depth_m": depth,
            "tablet_height_m": height,
            "wetted_fraction": np.minimum(depth / height, 1.0),
            "swelling_m": swelling,
        }
    )
    ts.to_csv(run / "timeseries.csv", index=False)
    (run / "log.txt").write_text("")
    par = {"stop": "max", "scheme": "quasistatic", "end_time": 120.0, "dt_max": 0.1, "stop_measure": "front_face"}
    res = {"stop_measure": "front_face", "stop_min_hold_s": 0.0, "h0_m": 1e-3}
    publish_manifest(run, dict(manifest("disintegration", par), results=res))
    df = max_replay(tmp_path / "runs").set_index("mark_pct")
    assert list(df.index) == [10, 25, 50, 75, 90]
    # at 25 % of the wall: the expected end is 1.5 x the dry height's arrival (15 s); the front reaches the tablet's
    # height of that update (1 mm + 0.2 mm x t_k / 12 s) at 10 x that height in mm
    k = int(np.searchsorted(ts.wall_s, 0.25 * ts.wall_s.iloc[-1]))
    t_k, left = t[k], ts.wall_s.iloc[-1] - k
    t_through = 10.0 * (1.0 + 0.2 * t_k / 12.0)
    row = df.loc[25]
    assert not row.front_through
    assert row.before_over_actual == pytest.approx((15.0 - t_k) / 0.1 / left, rel=1e-2)
    assert row.since_over_actual == pytest.approx(
        ((t_through - t_k) / 0.01 + (15.0 - t_through) / 0.1) / left, rel=1e-2
    )
    assert df.loc[90].front_through and df.loc[90].before_over_actual == df.loc[90].since_over_actual
    text = max_replay_text(df.reset_index())
    assert "of the 1 finished ones" in text and "25 %: " in text and max_replay_text(df.iloc[:0]) == ""


def test_a_replay_whose_runs_are_gone_keeps_its_committed_rows_and_sentence(tmp_path):
    import pandas as pd

    from benchmarks.eta_accuracy import BREAK_UP_LEAD, KEPT, kept_break_up_text, kept_replay

    csv = tmp_path / "replay.csv"
    fresh = pd.DataFrame({"run": ["a"], "mark_pct": [25]})
    assert kept_replay(csv, fresh).equals(fresh) and csv.exists()  # runs here: written
    assert kept_replay(csv, fresh.iloc[:0])["run"].tolist() == ["a"]  # none here: the committed rows
    old = tmp_path / "section.md"
    old.write_text(f"## head\n\n{BREAK_UP_LEAD}, ... of the 90 finished ones here (median): 25 %: 4 -> 3.\n")
    text = kept_break_up_text(old, pd.DataFrame())
    assert "of its last run (" in text and "ones here" not in text and text.endswith(KEPT + "\n")
    old.write_text(text)
    assert kept_break_up_text(old, pd.DataFrame()) == text  # kept again: the same sentence, said once
    assert kept_break_up_text(old, fresh) is None  # the replay's own rows win
