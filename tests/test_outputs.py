"""Atomic outputs: complete or absent, with ordinary permissions."""

import os

import pytest

from runfolder.files import atomic_path, write_text
from runfolder.progress import ProgressLog


def test_written_files_get_umask_permissions_not_mkstemps_0600(tmp_path):
    umask = os.umask(0)
    os.umask(umask)
    p = write_text(tmp_path / "a.txt", "x")
    assert os.stat(p).st_mode & 0o777 == 0o666 & ~umask


def test_a_failed_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path):
    p = write_text(tmp_path / "a.txt", "old")
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash")
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]


class _Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_progress_eta_of_a_fresh_run_extrapolates_from_the_start(tmp_path):
    clock = _Clock()
    log = ProgressLog(tmp_path / "log.txt", clock=clock)
    clock.t += 10.0
    log("update 1", 0.01)
    clock.t += 90.0
    log("update 2", 0.25)  # 100 s for 25 %: 300 s to go
    log.close()
    lines = (tmp_path / "log.txt").read_text().splitlines()
    assert lines[-1].endswith("|  25.0 % | ETA     300 s")
    assert lines[0].endswith("|   1.0 % | ETA     990 s")


def test_progress_eta_of_a_resumed_run_uses_its_own_rate(tmp_path):
    """Resumed at 80 %: 60 s for the next 5 % means 180 s for the last 15 %, not 60 s x 0.15/0.85."""
    (tmp_path / "log.txt").write_text("[ 6000.0 s] before the kill\n")
    clock = _Clock()
    log = ProgressLog(tmp_path / "log.txt", clock=clock)
    clock.t += 15.0
    log("update 751", 0.80)
    clock.t += 60.0
    log("update 760", 0.85)
    log.close()
    lines = (tmp_path / "log.txt").read_text().splitlines()
    assert lines[0] == "[ 6000.0 s] before the kill"  # appended, never truncated
    assert lines[1].endswith("|  80.0 % | ETA       ? s")
    assert lines[2].endswith("|  85.0 % | ETA     180 s")
