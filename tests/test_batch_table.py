"""bin/yade-batch checks a yade-batch table before YADE's reader runs (issue 23): every table a job would fail
on ends in one line naming file, line, column and value, exit 2, and nothing starts or is written."""

import re
import subprocess
from pathlib import Path

import pytest

from campaigns.batch import TableError, check_table, read_table, split_arguments

ROOT = Path(__file__).resolve().parent.parent
COMPACT = ROOT / "yade_scripts" / "compact.py"
DISINTEGRATE = ROOT / "yade_scripts" / "disintegrate.py"
GOOD = "formulation n_particles die_radius out description\n'PH101_e22' {'PH101':200} 0.25e-3 '{out}' a\n"


def table(tmp_path, text, name="t.table"):
    path = tmp_path / name
    path.write_text(text.replace("{out}", str(tmp_path / "run")))
    return path


@pytest.mark.parametrize(
    "text, message",
    [
        ("formulation bogus\n'PH101_e22' 1\n", "column 'bogus' is not a parameter of compact.py; allowed: "),
        ("formulation seed\n'PH101_e22'\n", "line 2: 1 values for 2 columns"),
        ("description formulation out\na 'PH101_e22' runs/x\n", "line 2, column out: 'runs/x' is not a literal"),
        ("formulation seed\n'PH101_e22' __import__('os').getcwd()\n", "column seed: .* is not a literal"),
        ("formulation seed\n= 3\n", "line 2, column formulation: '=' repeats the line above, and there is none"),
        ("formulation pressure\n'PH101_e22' -5\n", "line 2.*pressure"),
        ("formulation\n'PH101_e99'\n", "line 2.*formulation"),
        ("# only a comment\n\n", "no heading line"),
        ("formulation threads\n'PH101_e22' 0\n", "line 2.*threads"),
        ("formulation out\n'PH101_e22' 'runs/x'\n", "line 2: without a description column .* add a description"),
    ],
)
def test_a_bad_compaction_table_is_one_clear_error(tmp_path, text, message):
    with pytest.raises(TableError, match=message):
        check_table(table(tmp_path, text), COMPACT)


def test_good_tables_pass_as_yade_reads_them(tmp_path):
    path = table(tmp_path, GOOD + "= = = '{out}2' b  # a comment\n\n")
    _, rows = read_table(path)
    assert sorted(rows) == [2, 3] and rows[3]["formulation"] == "'PH101_e22'"  # '=' took the value above
    assert check_table(path, COMPACT) == 2
    for shipped in sorted((ROOT / "params" / "batch").glob("*.table")):
        assert check_table(shipped, DISINTEGRATE if "disintegration" in shipped.name else COMPACT) > 0


def test_a_finished_out_is_refused_in_the_table(tmp_path):
    path = table(tmp_path, GOOD)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "manifest.json").write_text("{}")
    with pytest.raises(TableError, match="holds a finished run.*overwrite=1"):
        check_table(path, COMPACT)
    ok = table(tmp_path, GOOD.replace("description\n", "description overwrite\n").replace(" a\n", " a 1\n"), "o.table")
    assert check_table(ok, COMPACT) == 1


def test_disintegration_columns_are_checked_before_their_state_exists(tmp_path):
    path = table(tmp_path, f"description state end_time\na '{tmp_path}/later' -1\n")
    with pytest.raises(TableError, match="end_time"):
        check_table(path, DISINTEGRATE)
    assert (
        check_table(table(tmp_path, f"description state end_time\na '{tmp_path}/later' 2.0\n", "b.table"), DISINTEGRATE)
        == 1
    )


def test_the_launcher_finds_table_and_script_among_yade_batch_options():
    opts, pos = split_arguments(["-j", "2", "--log", "x/@.log", "--disable-pynotify", "T.table", "s.py"])
    assert pos == ["T.table", "s.py"] and opts[:2] == ["-j", "2"]


def test_bin_yade_batch_exits_2_with_one_line_and_starts_nothing(tmp_path):
    path = table(tmp_path, "description formulation out\na 'PH101_e22' runs/x\n")
    res = subprocess.run(
        [str(ROOT / "bin" / "yade-batch"), "-j", "1", str(path), str(COMPACT)],
        capture_output=True,
        text=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin", "PROJECT_BATCH_LOGS": str(tmp_path / "logs")},
    )
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and res.stderr.startswith(f"ERROR: {path}, line 2, column out"), res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "logs").exists()
    res = subprocess.run(
        [str(ROOT / "bin" / "yade-batch"), "--check-only", str(path.with_name("none.table")), str(COMPACT)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and "no such table file" in res.stderr


@pytest.mark.yade
@pytest.mark.parametrize(
    "script, text, message",
    [
        (COMPACT, "description formulation bogus\na 'PH101_e22' 1\n", "column 'bogus' is not a parameter"),
        (COMPACT, "description formulation seed\na 'PH101_e22'\n", "line 2: 2 values for 3 columns"),
        (DISINTEGRATE, "description state end_time\na runs/x 1.0\n", "line 2, column state: 'runs/x' is not a literal"),
        # YADE's reader would eval this (and run a default compaction): the job checks its line before
        (COMPACT, "description seed\na __import__('os').getpid()\n", "column seed: .* is not a literal"),
    ],
)
def test_a_table_yade_cannot_read_given_to_the_script_itself_is_one_clear_error(tmp_path, script, text, message):
    """``YADE_BATCH=table:2 bin/yade -n -x script``: YADE's own reader fails before the project's checks; the
    script explains it in one line (params.batch_table) and exits 2, without a traceback and writing nothing."""
    import os

    path = table(tmp_path, text)
    res = subprocess.run(
        [str(ROOT / "bin" / "yade"), "-n", "-x", str(script)],
        cwd=tmp_path,
        env={**os.environ, "YADE_BATCH": f"{path}:2"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2, res.stdout[-2000:] + res.stderr[-2000:]
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("ERROR")]
    assert len(errors) == 1 and re.search(message, errors[0]), res.stderr[-2000:]
    assert "Traceback" not in res.stderr + res.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.table"]


def test_a_relative_path_that_climbs_out_is_refused_and_an_absolute_one_is_taken_as_typed(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    climbs = table(tmp_path, "description formulation out\na 'PH101_e22' '../../../../tmp/elsewhere'\n")
    with pytest.raises(TableError, match="column out: .* leads out of the working folder and the project"):
        check_table(climbs, COMPACT)
    inside = table(tmp_path, "description formulation out\na 'PH101_e22' 'runs/x'\n", "in.table")
    assert check_table(inside, COMPACT) == 1
    absolute = table(tmp_path, f"description formulation out\na 'PH101_e22' '{tmp_path.parent}/y'\n", "abs.table")
    assert check_table(absolute, COMPACT) == 1


def test_rows_with_different_formulation_files_are_each_checked_on_their_own(tmp_path):
    from campaigns.batch import check_table

    files = []
    for name, comps in (("A", "PH101 = 95, SSG = 5"), ("B", "PH101 = 95, CCS = 5")):
        f = tmp_path / f"{name}.toml"
        f.write_text(
            f"[formulation]\ncomponents = {{ {comps} }}\n"
            'pressure = { value = 150, unit = "MPa", source = "t" }\n'
            'porosity = { value = 15, unit = "%", source = "t" }\n'
        )
        files.append(f)
    table = tmp_path / "t.table"
    rows = "".join(f"{f.stem} '{f}' '{tmp_path / ('out_' + f.stem)}'\n" for f in files)
    table.write_text("description formulation_file out\n" + rows)
    assert check_table(table, ROOT / "yade_scripts" / "compact.py") == 2
