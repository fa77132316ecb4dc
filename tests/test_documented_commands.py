"""The README's own commands listen on loopback only (issue 23): ``bin/yade -n -x`` for a compaction and a
disintegration and ``bin/yade-batch`` for a table, each watched while it runs (every listening TCP socket of
its process tree, polled).  YADE opens its Python prompt (9000+) and XMLRPC server (21000+), yade-batch its
status page (9080+): plain, they bind all interfaces.  The DoE's backends are covered in test_doe*.py, the
calibration in test_calibration.py."""

import os
import subprocess
from pathlib import Path

import pytest

from launch.netcheck import ListenWatcher
from runfolder.manifest import finished_manifest

ROOT = Path(__file__).resolve().parent.parent
TINY = "description formulation n_particles die_radius voxel_box_shrink_d50 curve_voxel_resolution seed out\n"
TINY_ROW = "{name} 'PH101_e22' {{'PH101':150}} 0.22e-3 0.5 0 5 '{out}'\n"


def watched(cmd, tmp_path, env=None):
    """Run ``cmd`` from the project root; (completed process, every socket seen, the sockets beyond loopback)."""
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env={**os.environ, **(env or {})}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    with ListenWatcher(proc.pid, 0.1) as w:
        out, _ = proc.communicate(timeout=600)
    return proc.returncode, out, w


@pytest.mark.yade
def test_bin_yade_compaction_and_disintegration_listen_on_loopback_only(tmp_path):
    table = tmp_path / "c.table"
    table.write_text(TINY + TINY_ROW.format(name="c", out=tmp_path / "compact"))
    code, out, w = watched(
        [str(ROOT / "bin" / "yade"), "-n", "-x", "yade_scripts/compact.py"], tmp_path, env={"YADE_BATCH": f"{table}:2"}
    )
    assert code == 0, out[-3000:]
    assert finished_manifest(tmp_path / "compact")["kind"] == "compaction"
    assert any(port >= 9000 for _, _, port in w.seen), f"no YADE server seen: {w.seen} after {w.polls} polls"
    assert w.exposed() == [], w.exposed()

    table = tmp_path / "d.table"
    table.write_text(f"state end_time out\n'{tmp_path / 'compact'}' 0.3 '{tmp_path / 'dis'}'\n")
    code, out, w = watched(
        [str(ROOT / "bin" / "yade"), "-n", "-x", "yade_scripts/disintegrate.py"],
        tmp_path,
        env={"YADE_BATCH": f"{table}:2"},
    )
    assert code == 0, out[-3000:]
    assert finished_manifest(tmp_path / "dis")["kind"] == "disintegration"
    assert w.seen and w.exposed() == [], (w.seen, w.exposed())


@pytest.mark.yade
def test_bin_yade_batch_checks_runs_and_logs_under_runs_on_loopback_only(tmp_path):
    table = tmp_path / "two.table"
    table.write_text(
        TINY + TINY_ROW.format(name="a", out=tmp_path / "a") + TINY_ROW.format(name="b", out=tmp_path / "b")
    )
    logs = tmp_path / "logs"
    code, out, w = watched(
        [str(ROOT / "bin" / "yade-batch"), "-j", "2", "--disable-pynotify", str(table), "yade_scripts/compact.py"],
        tmp_path,
        env={"PROJECT_BATCH_LOGS": str(logs)},
    )
    assert code == 0, out[-3000:]
    assert all(finished_manifest(tmp_path / n) for n in ("a", "b"))
    assert len(list((logs / "two").glob("*.log"))) == 2  # not beside the script
    assert not list((ROOT / "yade_scripts").glob("*.log"))
    assert any(9080 <= port < 11000 and addr == "127.0.0.1" for _, addr, port in w.seen), w.seen  # status page
    assert w.exposed() == [], w.exposed()


@pytest.mark.yade
def test_yade_batch_jobs_end_when_yade_batch_is_killed(tmp_path, cmdline):
    """yade-batch starts its jobs with os.system: SIGKILLed, it used to leave them running (parent 1).  Through
    the launcher each job watches its yade-batch and ends within about a second of it."""
    import signal
    import time

    import psutil

    table = tmp_path / "long.table"
    row = "{name} 'PH101_e22' {{'PH101':3000}} 0.6e-3 0.5 0 5 '{out}'\n"  # runs for minutes
    table.write_text(TINY + row.format(name="a", out=tmp_path / "a") + row.format(name="b", out=tmp_path / "b"))
    proc = subprocess.Popen(
        [str(ROOT / "bin" / "yade-batch"), "-j", "2", "--disable-pynotify", str(table), "yade_scripts/compact.py"],
        cwd=ROOT,
        env={**os.environ, "PROJECT_BATCH_LOGS": str(tmp_path / "logs")},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    batch = psutil.Process(proc.pid)
    jobs = []
    for _ in range(300):
        jobs = [c for c in batch.children(recursive=True) if " -x " in f" {cmdline(c)} " and "yade" in cmdline(c)]
        if len(jobs) == 2:
            break
        time.sleep(0.2)
    assert len(jobs) == 2, "the two jobs did not start"
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    gone, alive = psutil.wait_procs(jobs, timeout=10)
    try:
        assert alive == [], f"jobs still running after yade-batch was killed: {[p.pid for p in alive]}"
    finally:
        for p in alive:
            p.kill()
    assert not (tmp_path / "a" / "manifest.json").exists()


@pytest.mark.yade
def test_a_driver_interrupted_with_jobs_queued_in_its_thread_pool_starts_none_of_them(tmp_path):
    """SIGTERM to a driver whose pool still holds jobs: the running YADE ends and no queued one starts (before, the
    pool went on to the next job after the signal)."""
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "sleep.py").write_text("import time\ntime.sleep(60)\n")
    driver = tmp_path / "driver.py"
    driver.write_text(
        "import sys\nfrom concurrent.futures import ThreadPoolExecutor\nfrom pathlib import Path\n"
        f"sys.path.insert(0, {str(ROOT)!r})\n"
        "from launch.process import interrupt_on_signals, run_script\n"
        "interrupt_on_signals()\n"
        f"root = Path({str(tmp_path)!r})\n"
        "with ThreadPoolExecutor(max_workers=1) as pool:\n"
        "    list(pool.map(lambda k: run_script(str(root / 'sleep.py'), {}, root / f'job{k}'), range(3)))\n"
    )
    proc = subprocess.Popen([sys.executable, str(driver)], stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (tmp_path / "job0" / "yade.out").exists() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert not (tmp_path / "job1").exists() and not (tmp_path / "job2").exists()
