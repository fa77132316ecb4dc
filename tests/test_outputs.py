"""Atomic outputs: complete or absent, with ordinary permissions."""

import os

import pytest

from analysis.outputs import atomic_path, write_text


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
