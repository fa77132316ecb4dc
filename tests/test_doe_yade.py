"""Virtual DoE with real YADE runs (issue 6): the tiny 2 x 2 DoE on a two-worker Dask local cluster
(compaction + disintegration, a broken point, resume after a deleted point) and the yade-batch
backend with its status server kept on loopback."""

import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from doe import expand, load_spec, run_sweep
from doe.state import read_status
from launch.netcheck import ListenWatcher
from runfolder.manifest import finished_manifest

ROOT = Path(__file__).resolve().parent.parent
TINY = ROOT / "params" / "doe" / "tiny.toml"


@pytest.mark.yade
def test_yade_batch_backend_runs_points_and_nothing_listens_beyond_loopback(tmp_path):
    """Two tiny compactions through yade-batch (doe/yade_batch_loopback.py): every listening socket of
    yade-batch and its yade processes, polled every 0.2 s, is on 127.0.0.1 / ::1 - including the status
    server, which plain yade-batch binds to all interfaces."""
    text = (
        TINY.read_text().replace('name = "tiny"', 'name = "tiny_yb"').replace("eps0_pct = [15, 22]", "eps0_pct = [22]")
    )
    text = (
        text.replace("[doe]\n", '[doe]\nstages = ["compaction"]\n', 1)
        .replace('method = "search"', 'method = "relation"')
        .replace("max_compactions = 3", "max_compactions = 1")
    )
    spec_path = tmp_path / "tiny_yb.toml"
    spec_path.write_text(text)
    spec = load_spec(spec_path)
    watchers = []

    def watch(pid):
        w = ListenWatcher(pid, 0.2)
        w.__enter__()
        watchers.append(w)

    from doe import backends
    from doe.sweep import Progress, prepare

    out = tmp_path / "sweep"
    pts = prepare(spec, out)
    progress = Progress(out, [p.id for p in pts], 2, quiet=True)
    try:
        res = backends.run_yade_batch(
            pts, out, progress, jobs=2, threads=1, table_dir=tmp_path / "tables", watcher=watch
        )
    finally:
        for w in watchers:
            w.__exit__(None, None, None)
    assert sorted(r["id"] for r in res if r["state"] == "done") == ["e22_c0", "e22_c5"], res
    tables = sorted((tmp_path / "tables").glob("round*.table"))
    assert [t.name for t in tables] == ["round01_compact_0.table"]
    for pid in ("e22_c0", "e22_c5"):
        log = out / "points" / pid / "compaction_1.job" / "yade.out"
        assert "done:" in log.read_text()  # yade-batch's --log put the job log where the other backends put it
        assert finished_manifest(out / "points" / pid / "compaction_1")["kind"] == "compaction"
    seen = set().union(*(w.seen for w in watchers))
    assert sum(w.polls for w in watchers) > 5
    exposed = [s for w in watchers for s in w.exposed()]
    assert exposed == [], f"listening beyond loopback: {exposed}"
    # the status server ran (so the check saw it) and was on loopback
    assert any(9080 <= port < 11000 and addr == "127.0.0.1" for _, addr, port in seen), seen
    (out / "listeners.json").write_text(json.dumps(sorted(seen)))


@pytest.mark.yade
def test_tiny_2x2_doe_on_a_dask_local_cluster_fails_one_point_and_resumes(tmp_path):
    """The CI DoE: 2 x 2 tiny tablets, compaction + disintegration on two local Dask workers.

    Run 1: one point broken on purpose (its compaction gets an invalid parameter) -> it is
    reported failed with its log, the other three complete.  Then one completed point's
    folder is deleted and the sweep resumed: only that point (and the still broken one) run
    again; the others are skipped untouched.  Results, Figure 6.10 maps and the report are built.
    """
    spec = load_spec(TINY)
    out = tmp_path / "doe_tiny"
    points = expand(spec)
    broken = points[3]
    assert broken.id == "e22_c5"
    broken.jobs[0].params["pressure_convention"] = "broken"  # compact.py refuses it (exit code 2)
    with ListenWatcher(os.getpid(), 0.5) as w:
        res = run_sweep(spec, out, backend="dask", workers=2, points=points, quiet=True)
    assert res["failed"] == ["e22_c5"], (res, (out / "progress.log").read_text())
    assert res["done"] == ["e15_c0", "e15_c5", "e22_c0"]
    assert w.seen, "the watcher saw no listening socket at all (the Dask scheduler listens): is it watching the sweep?"
    assert w.exposed() == [], w.exposed()
    st = read_status(out / "points" / "e22_c5")
    assert st["state"] == "failed" and st["returncode"] == 2 and "pressure_convention" in Path(st["log"]).read_text()

    df = pd.read_csv(out / "results.csv").set_index("point")
    done = df.loc[["e15_c0", "e15_c5", "e22_c0"]]
    assert (done.status == "done").all() and (df.status["e22_c5"] == "failed")
    for col in (
        "pressure_MPa",
        "eps0_pct",
        "t_star_max",
        "t_max_s",
        "swelling_max_um",
        "released_fraction_final",
        "released_fraction_at_0.2s",
    ):
        assert done[col].notna().all(), col
    assert (done.eps0_error_pct.abs() < 3.0).all(), done.eps0_error_pct  # tiny tablets: noisy, but near the target
    assert (done.compactions >= 1).all() and (done.compactions <= 3).all()
    assert (done.z > 0).all() and set(done.z_method) <= {
        "Table 6.4 PH101_e15",
        "Table 6.4 PH101_CCS5",
        "Table 6.4 PH101_e22",
    }
    log = (out / "progress.log").read_text()
    assert "3/4 done" in log and "1 failed" in log and "ETA" in log and "[dask] scheduler tcp://127.0.0.1:" in log

    # resume after deleting one completed point
    keep = {p: (out / "points" / p / "disintegration" / "manifest.json").read_text() for p in ("e15_c5", "e22_c0")}
    shutil.rmtree(out / "points" / "e15_c0")
    res2 = run_sweep(spec, out, backend="dask", workers=2, points=points, quiet=True)
    assert sorted(res2["skipped"]) == ["e15_c5", "e22_c0"]
    assert res2["done"] == ["e15_c0", "e15_c5", "e22_c0"] and res2["failed"] == ["e22_c5"]
    for p, text in keep.items():
        assert (out / "points" / p / "disintegration" / "manifest.json").read_text() == text  # untouched
    assert finished_manifest(out / "points" / "e15_c0" / "disintegration")["kind"] == "disintegration"

    from doe.maps import maps_for_sweep

    pngs = maps_for_sweep(out)
    assert pngs[0].exists()
    from doe.report import build_report

    page = build_report(out).read_text()
    assert "e22_c5" in page and "Failed points" in page


@pytest.mark.yade
@pytest.mark.parametrize("backend, sig", [("local", "SIGINT"), ("yade-batch", "SIGTERM")])
def test_a_signal_ends_the_sweep_and_its_yade_processes_within_seconds_and_the_same_command_resumes(
    tmp_path, backend, sig, cmdline
):
    """Ctrl-C (SIGINT) or SIGTERM to ``python -m doe run`` while points run: exit 130, no YADE process left,
    the running points queued again (``interrupted``); the same command then completes."""
    import signal
    import subprocess
    import time

    import psutil

    out = tmp_path / "sweep"
    spec = tmp_path / "tiny.toml"
    spec.write_text(  # two of the four points (enough to have two running at once)
        TINY.read_text()
        .replace('prior = "params/doe/tiny_prior.csv"', f'prior = "{ROOT}/params/doe/tiny_prior.csv"')
        .replace("eps0_pct = [15, 22]", "eps0_pct = [22]")
    )
    cmd = [
        str(ROOT / ".venv" / "bin" / "python"),
        "-m",
        "doe",
        "run",
        str(spec),
        "--backend",
        backend,
        "--workers",
        "2",
        "--out",
        str(out),
        "--quiet",
        "--table-dir",
        str(tmp_path / "tables"),
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    me = psutil.Process(proc.pid)
    deadline = time.time() + 120
    while time.time() < deadline and not any("yade" in cmdline(c) for c in me.children(recursive=True)):
        time.sleep(0.2)
    time.sleep(2.0)  # YADE is running the points
    kids = me.children(recursive=True)
    assert any("yade" in cmdline(c) for c in kids), "no YADE process started"
    proc.send_signal(getattr(signal, sig))
    text, _ = proc.communicate(timeout=60)  # a guard against a hang, not a measurement (docs/reliability.md)
    assert proc.returncode == 130, text[-3000:]  # interrupted, not run to the end: its points were still running
    assert "the same command resumes the sweep" in text
    _, alive = psutil.wait_procs(kids, timeout=5)
    assert alive == [], f"left running: {[p.cmdline() for p in alive]}"
    states = {p.name: read_status(p) for p in (out / "points").iterdir()}
    assert not any(s.get("state") == "running" for s in states.values()), states
    assert any(s.get("interrupted") for s in states.values()), states
    assert "interrupted" in (out / "progress.log").read_text()
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert "2 done" in again.stdout and "0 failed" in again.stdout


@pytest.mark.yade
def test_a_dask_worker_killed_mid_point_takes_its_yade_process_with_it(tmp_path, cmdline):
    """Issue 23: a Dask worker killed (SIGKILL) while its point runs used to leave the YADE child running (parent
    1) while Dask reran the point into the same folder. The child dies with the worker (PR_SET_PDEATHSIG), and a
    rerun into that folder could not mix with it anyway (run-folder lock)."""
    import signal
    import subprocess
    import time

    import psutil

    spec = tmp_path / "tiny.toml"
    spec.write_text(
        TINY.read_text()
        .replace('prior = "params/doe/tiny_prior.csv"', f'prior = "{ROOT}/params/doe/tiny_prior.csv"')
        .replace("eps0_pct = [15, 22]", "eps0_pct = [22]")
    )
    cmd = [str(ROOT / ".venv" / "bin" / "python"), "-m", "doe", "run", str(spec), "--backend", "dask",
           "--workers", "2", "--out", str(tmp_path / "sweep"), "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        me = psutil.Process(proc.pid)
        yade = None
        deadline = time.time() + 120
        while yade is None and time.time() < deadline:
            kids = [c for c in me.children(recursive=True) if "loopback.py" in cmdline(c)]
            yade = kids[0] if kids else None
            time.sleep(0.2)
        assert yade is not None, "no YADE process started"
        worker = psutil.Process(yade.ppid())
        assert "loopback.py" not in " ".join(worker.cmdline())  # the Dask worker process, not the launcher
        os.kill(worker.pid, signal.SIGKILL)
        gone, alive = psutil.wait_procs([yade], timeout=10)
        assert alive == [], "the YADE process outlived its killed Dask worker"
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)


def test_a_doe_over_the_disintegrant_and_a_second_filler_runs_blends_from_their_own_formulation_files(tmp_path):
    """The general factors (issue 21): CCS or SSG at 5 %, with 0 or 10 % PH102; each point writes its blend's
    formulation file, compacts and swells it, and the results and maps are per disintegrant."""
    import pandas as pd

    from doe.__main__ import main as doe_main

    out = tmp_path / "blends"
    assert (
        doe_main(
            [
                "run",
                str(ROOT / "params" / "doe" / "blends_tiny.toml"),
                "--backend",
                "local",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    res = pd.read_csv(out / "results.csv")
    assert sorted(res.point) == ["e18_CCS-5_PH102-0", "e18_CCS-5_PH102-10", "e18_SSG-5_PH102-0", "e18_SSG-5_PH102-10"]
    assert (res.status == "done").all(), res[["point", "status"]]
    ssg = res[res.disintegrant == "SSG"]
    assert (ssg.c_ccs_pct == 0).all() and (ssg.disintegrant_pct == 5).all()
    assert "PH102 10 %" in res.set_index("point").loc["e18_SSG-5_PH102-10", "components"]
    man = finished_manifest(out / "points" / "e18_SSG-5_PH102-10" / "compaction_1")
    assert man["parameters"]["formulation"] == "doe_e18_SSG-5_PH102-10"
    assert set(man["results"]["particles"]) == {"PH101", "PH102", "SSG"}
    assert (out / "fig_6_10_CCS.png").exists() and (out / "fig_6_10_SSG.png").exists()
