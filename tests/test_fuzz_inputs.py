"""Hostile inputs beyond the run parameters (issue 23's fuzz suite, second part): DoE specs, yade-batch tables,
the characterisation's command line and the report's run folders.  Each draws its inputs with hypothesis and
asserts a clean outcome - a result, or the entry point's own error (one line, exit 2) - and never another
exception or a file written where it was refused."""

import re
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_fuzz_configs import toml_literal

from analysis import report
from doe import load_spec
from params import ParameterError
from params.batch_table import TableError, table_rows
from swelling import characterise

ROOT = Path(__file__).resolve().parent.parent
TINY = (
    (ROOT / "params" / "doe" / "tiny.toml")
    .read_text()
    .replace('prior = "params/doe/tiny_prior.csv"', f'prior = "{ROOT}/params/doe/tiny_prior.csv"')
)
FUZZ = settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
ASSIGNMENTS = list(re.finditer(r"(?m)^(\w+) = (.*?)(\s*#.*)?$", TINY))


@FUZZ
@given(where=st.integers(min_value=0, max_value=10**6), literal=toml_literal())
def test_a_hostile_value_in_a_doe_spec_is_a_parameter_error_naming_the_file(tmp_path_factory, where, literal):
    m = ASSIGNMENTS[where % len(ASSIGNMENTS)]
    text = TINY[: m.start(2)] + literal + TINY[m.end(2) :]
    path = tmp_path_factory.mktemp("spec") / "spec.toml"
    path.write_text(text)
    try:
        load_spec(path)
    except ParameterError as exc:
        assert str(path) in str(exc) or "spec.toml" in str(exc), str(exc)


CELL = st.one_of(
    st.text(alphabet=st.characters(blacklist_categories=("Cs", "Cc", "Zs")), min_size=1, max_size=12),
    st.sampled_from(["=", "*", "'x'", "runs/x", "1e400", "__import__('os')", "[1,", "{'PH101':-5}", "nan", "inf"]),
)
DECLARED = {"formulation", "seed", "pressure", "out", "n_particles"}


@FUZZ
@given(
    head=st.lists(st.sampled_from(sorted(DECLARED) + ["description", "!OMP_NUM_THREADS", "bogus"]), max_size=4),
    rows=st.lists(st.lists(CELL, max_size=5), max_size=3),
)
def test_a_hostile_yade_batch_table_is_read_or_refused_in_one_line(tmp_path_factory, head, rows):
    path = tmp_path_factory.mktemp("table") / "t.table"
    path.write_text("\n".join([" ".join(head)] + [" ".join(r) for r in rows]) + "\n")
    try:
        parsed = table_rows(path, DECLARED)
    except TableError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc), str(exc)
        return
    for values in parsed.values():  # what YADE would eval is a literal, or the default ('*')
        assert set(values) <= DECLARED


FLAGS = ["--fps", "--magnification", "--pixel-size", "--density", "--frame-step", "--start-frame", "--material"]
VALUES = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "0", "-1", "1e400", "3", "2.5", "", "CCS", "PH101", "x"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@FUZZ
@given(pairs=st.lists(st.tuples(st.sampled_from(FLAGS), VALUES), max_size=5))
def test_hostile_characterisation_flags_end_in_exit_2_and_write_nothing(tmp_path_factory, pairs):
    out = tmp_path_factory.mktemp("char") / "out"
    argv = ["no_such_video.mp4", "--out", str(out)] + [x for pair in pairs for x in pair]
    try:
        code = characterise.main(argv)
    except SystemExit as stop:  # argparse: one usage line
        code = stop.code
    assert code == 2
    assert not out.exists()


FILES = {
    "manifest.json": st.one_of(
        st.just("{not json"),
        st.just(""),
        st.just('{"kind": "disintegration"}'),
        st.just('{"kind": "disintegration", "results": {}, "files": {"timeseries.csv": {"bytes": 1}}}'),
        st.just('{"kind": "compaction", "results": 5}'),
        st.just("[]"),
    ),
    "timeseries.csv": st.one_of(st.just(""), st.just("time_s\n1\n"), st.just("a,b\n1"), st.just("\x00\x01")),
    "compaction.csv": st.one_of(st.just(""), st.just("time_s,phase\n0,load\n")),
}


@settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(files=st.dictionaries(st.sampled_from(sorted(FILES)), st.just(None), max_size=3), data=st.data())
def test_a_hostile_run_folder_gets_a_report_or_one_line_and_exit_2(tmp_path_factory, files, data):
    run = tmp_path_factory.mktemp("run")
    for name in files:
        (run / name).write_text(data.draw(FILES[name]))
    before = sorted(p.name for p in run.iterdir())
    try:
        code = report.main([str(run), "--no-voxels"])
    except SystemExit as stop:
        code = stop.code
    assert code in (0, 2)
    if code == 2:
        assert sorted(p.name for p in run.iterdir()) == before  # refused: nothing written
