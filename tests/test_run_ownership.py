"""Run folders are owned and checkpoints verified (issue 23): one live writer per run folder, a stale lock is
taken over, a corrupted checkpoint is never resumed and the previous good one is used instead."""

import json
import os

import pandas as pd
import pytest

from disintegration.driver import EXIT_DONE, DisintegrationRun
from params import ParameterError
from runfolder.checkpoint import checkpoint_problem, latest_checkpoint
from runfolder.lock import RunFolderBusy, RunFolderFinished, RunLock, process_start_time, take_folder
from testdata.fake_engine import FakeEngine, Interrupted, fcc_packing, write_compaction_folder


@pytest.fixture()
def compact(tmp_path):
    return write_compaction_folder(
        tmp_path / "compact", *fcc_packing(radius=40e-6, tablet_radius=250e-6, height=260e-6)
    )


def test_a_second_writer_is_refused_and_a_stale_lock_taken_over(tmp_path):
    first = RunLock(tmp_path)
    assert first.acquire() is None
    with pytest.raises(RunFolderBusy, match="another process .* is writing this run folder"):
        RunLock(tmp_path).acquire()
    first.release()
    assert not (tmp_path / ".lock").exists()
    # a lock whose pid has gone (or now belongs to a process started at another time) is stale
    dead = {
        "host": first.owner["host"],
        "pid": os.getpid(),
        "start": (process_start_time(os.getpid()) or 0) + 1,
        "token": "x",
    }
    (tmp_path / ".lock").write_text(json.dumps(dead))
    second = RunLock(tmp_path)
    assert "stale lock" in second.acquire()
    second.release()


def start(compact, out, engine_kw=None, **raw):
    run = DisintegrationRun(dict(dict(state=str(compact), out=str(out), vtk=False), **raw), "test")
    if run.nothing_to_do:
        return run, None
    scene = run.open()
    return run, run.execute(FakeEngine.load(scene.state_file, **(engine_kw or {})))


def test_two_runs_cannot_write_one_folder(compact, tmp_path):
    out = tmp_path / "run"
    a = DisintegrationRun(dict(state=str(compact), out=str(out), vtk=False, stop="end_time", end_time=1.0), "test")
    a.open()
    b = DisintegrationRun(dict(state=str(compact), out=str(out), vtk=False, stop="end_time", end_time=1.0), "test")
    with pytest.raises(ParameterError, match="is writing this run folder"):
        b.open()
    assert a.execute(FakeEngine.load(str(compact / "state.yade.gz"))) == EXIT_DONE
    assert not (out / ".lock").exists()  # released when the run ends


@pytest.mark.parametrize("damage", ["truncate timeseries.csv", "garbage driver.json", "truncate state.yade.gz"])
def test_a_corrupted_checkpoint_is_passed_over_for_the_previous_one(compact, tmp_path, damage):
    kw = dict(stop="end_time", end_time=4.0, checkpoint_every=3, snapshot_interval=2.0)
    _, code = start(compact, tmp_path / "whole", **kw)
    assert code == EXIT_DONE
    with pytest.raises(Interrupted):
        start(compact, tmp_path / "cut", engine_kw={"interrupt_at_run": 150}, **kw)
    newest = tmp_path / "cut" / "checkpoint"
    what, name = damage.split(" ")
    target = newest / name
    if what == "truncate":
        target.write_bytes(target.read_bytes()[: target.stat().st_size // 2])
    else:
        target.write_text("{not json")
    assert checkpoint_problem(newest) is not None
    assert latest_checkpoint(tmp_path / "cut") == tmp_path / "cut" / "checkpoint.previous"
    _, code = start(compact, tmp_path / "cut", resume=1, **kw)
    assert code == EXIT_DONE
    log = (tmp_path / "cut" / "log.txt").read_text()
    assert "checkpoint failed its checks" in log and "resumed from checkpoint.previous" in log
    whole = pd.read_csv(tmp_path / "whole" / "timeseries.csv").drop(columns=["wall_s"])
    cut = pd.read_csv(tmp_path / "cut" / "timeseries.csv").drop(columns=["wall_s"])
    pd.testing.assert_frame_equal(whole, cut, check_exact=False, rtol=1e-12, atol=0)


def test_a_finished_run_is_refused_or_moved_aside_whole(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "manifest.json").write_text('{"kind": "compaction", "results": {}}')
    (out / "state.xml").write_text("old state")
    with pytest.raises(RunFolderFinished, match="a finished run is already there; allowed: another out, or overwrite"):
        take_folder(out)
    assert sorted(f.name for f in out.iterdir()) == ["manifest.json", "state.xml"]  # nothing written
    lock, notes = take_folder(out, overwrite=True)
    (aside,) = tmp_path.glob("run.replaced-*")
    assert (aside / "state.xml").read_text() == "old state" and (aside / "manifest.json").exists()
    assert [f.name for f in out.iterdir()] == [".lock"] and str(aside) in notes[0]
    # a second overwrite in the same second gets its own name
    (out / "manifest.json").write_text("{}")
    with pytest.raises(RunFolderBusy):  # ... but not while a live process holds the folder
        take_folder(out, overwrite=True)
    lock.release()
    lock2, _ = take_folder(out, overwrite=True)
    assert len(list(tmp_path.glob("run.replaced-*"))) == 2
    lock2.release()


def test_a_finished_disintegration_is_replaced_only_when_asked(compact, tmp_path):
    out = tmp_path / "run"
    kw = dict(stop="end_time", end_time=1.0)
    _, code = start(compact, out, **kw)
    assert code == EXIT_DONE
    first = (out / "manifest.json").read_text()
    with pytest.raises(ParameterError, match="a finished run is already there.*overwrite=1"):
        DisintegrationRun(dict(state=str(compact), out=str(out), vtk=False, **kw), "test")
    with pytest.raises(ParameterError, match="overwrite = 1 with resume = 1"):
        DisintegrationRun(dict(state=str(compact), out=str(out), vtk=False, overwrite=1, resume=1, **kw), "test")
    _, code = start(compact, out, overwrite=1, **kw)
    assert code == EXIT_DONE
    (aside,) = tmp_path.glob("run.replaced-*")
    assert (aside / "manifest.json").read_text() == first
    assert "is now" in (out / "log.txt").read_text()


def test_the_manifest_vouches_for_every_output_and_a_damaged_one_is_not_finished(compact, tmp_path):
    from runfolder.manifest import finished_manifest, finished_with, manifest_problem, output_files

    out = tmp_path / "run"
    _, code = start(compact, out, stop="end_time", end_time=1.0)
    assert code == EXIT_DONE
    man = json.loads((out / "manifest.json").read_text())
    named = set(man["files"])
    assert {"timeseries.csv", "snapshots/index.csv"} <= named and named == set(output_files(out))
    assert not any(n.startswith("checkpoint") or n in ("log.txt", "manifest.json") for n in named)
    assert manifest_problem(out) is None and finished_with(out, {"end_time": 1.0}) is not None
    ts = out / "timeseries.csv"
    ts.write_bytes(ts.read_bytes()[:-10])  # truncated after publishing
    assert "timeseries.csv has another size" in manifest_problem(out)
    assert finished_with(out, {"end_time": 1.0}) is None and finished_manifest(out) is None
    snap = sorted(n for n in named if n.endswith(".npz"))[0]
    ts.write_bytes(b"x" * man["files"]["timeseries.csv"]["bytes"])  # same size, other content
    assert "does not match its SHA-256" in manifest_problem(out)
    (out / snap).unlink()
    assert manifest_problem(out) == f"{snap} is missing"  # files are checked in name order: snapshots/ first


def test_a_compact_whose_files_do_not_match_its_manifest_is_refused_before_anything_is_written(compact, tmp_path):
    from runfolder.manifest import publish_manifest

    man = json.loads((compact / "manifest.json").read_text())
    publish_manifest(compact, man)  # the fake compact with checksums, as compact.py writes them now
    state = compact / "state.yade.gz"
    state.write_bytes(state.read_bytes()[:-100])
    with pytest.raises(ParameterError, match="state .* state.yade.gz has another size than the manifest's"):
        DisintegrationRun(dict(state=str(compact), out=str(tmp_path / "run")), "test")
    assert not (tmp_path / "run").exists()
    del man["parameters"]
    (compact / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(ParameterError, match="manifest.json has no parameters"):
        DisintegrationRun(dict(state=str(compact), out=str(tmp_path / "run")), "test")


@pytest.mark.parametrize("where", ["missing_parent", "a_file"])
def test_an_out_that_cannot_be_written_is_one_clear_error(tmp_path, where):
    from runfolder.lock import RunFolderUnusable

    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = blocker / "run" if where == "missing_parent" else blocker
    with pytest.raises(RunFolderUnusable, match="cannot be created or written .*allowed: a folder you can write"):
        take_folder(out)
    assert blocker.read_text() == "x"
