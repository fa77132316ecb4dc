"""``docs/reliability.md``: what the project guarantees about bad input, run folders and exposure, how it is
tested, and a catalogue of hostile cases run through the real entry points with their measured outcomes.

``make reliability`` (``python -m benchmarks.reliability``) runs every case of :data:`CASES` in a fresh
temporary folder - YADE scripts through ``bin/yade``, tables through ``bin/yade-batch --check-only``, the DoE,
the report and the characterisation as a user types them - and records the exit code, whether the output holds
a traceback, whether the error is one line, what was written where the case was refused, and whether a secret
planted in a refused file shows up in the output.  A case is ``clean`` when its expectation holds: ``refused``
(exit 2, one error line, no traceback, nothing written, nothing echoed), ``runs`` (exit 0), ``warns`` (exit 0
and a warning line).  About two minutes on this machine (each YADE start is a few seconds).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import pandas as pd

from campaigns.sections import SECTIONS, md_table
from runfolder.files import PROJECT_ROOT, write_csv, write_json, write_text
from runfolder.manifest import git_commit

BIN = PROJECT_ROOT / "bin"
PY = str(PROJECT_ROOT / ".venv" / "bin" / "python")
SECRET = "SECRET-7f3a"  # planted in files a case feeds in; no output may contain it
TINY_COMPACT = {
    "formulation": "'PH101_e22'",
    "n_particles": "{'PH101':150}",
    "die_radius": "0.22e-3",
    "voxel_box_shrink_d50": "0.5",
    "curve_voxel_resolution": "0",
    "seed": "5",
}


@dataclass
class Case:
    """One hostile input: ``argv`` (``{tmp}`` and ``{root}`` filled in), run in ``{tmp}`` after ``setup(tmp)``."""

    id: str
    klass: str
    what: str
    argv: list
    expect: str = "refused"
    setup: Callable[[Path], None] | None = None
    table: dict | None = None  # YADE_BATCH table for bin/yade cases: {column: value}
    env: dict = field(default_factory=dict)
    must_say: str = ""


def _table_text(cols: dict) -> str:
    return "description " + " ".join(cols) + "\nt " + " ".join(str(v) for v in cols.values()) + "\n"


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def _finished(kind: str, with_parameters: bool = True, state: str | None = "<state/>"):
    def setup(tmp: Path):
        run = tmp / "old"
        man = {"kind": kind, "results": {}, "created_utc": "x"}
        if with_parameters:
            man["parameters"] = {"formulation": "PH101_e15"}
        _write(run / "manifest.json", json.dumps(man))
        if state is not None:
            _write(run / "state.xml", state)

    return setup


def _finished_with_checksums(tmp: Path):
    from runfolder.manifest import publish_manifest

    run = tmp / "old"
    _write(run / "state.xml", "<state/>" * 100)
    publish_manifest(run, {"kind": "compaction", "results": {}, "parameters": {"formulation": "PH101_e15"}})
    (run / "state.xml").write_text("<state/>" * 50)  # damaged after it was published


def _not_a_run(tmp: Path):
    _write(tmp / "photos" / "a.txt", SECRET)


def _truncated_run(tmp: Path):
    from testdata.synthetic_run import write_disintegration_run

    write_disintegration_run(tmp / "run")
    ts = tmp / "run" / "timeseries.csv"
    ts.write_text("".join(ts.read_text().splitlines(keepends=True)[:-4]))


def _garbage_timeseries(tmp: Path):
    _write(tmp / "run" / "timeseries.csv", f"{SECRET}\x00\x01")


def _spec(replace: dict, outside: bool = False):
    def setup(tmp: Path):
        text = (PROJECT_ROOT / "params" / "doe" / "tiny.toml").read_text()
        text = text.replace(
            'prior = "params/doe/tiny_prior.csv"', f'prior = "{PROJECT_ROOT}/params/doe/tiny_prior.csv"'
        )
        for a, b in replace.items():
            assert a in text, a
            text = text.replace(a, b)
        _write(tmp / "spec.toml", text)
        _write(tmp / "secret.csv", f"{SECRET},1\n")

    return setup


def _table_file(text: str):
    def setup(tmp: Path):
        _write(tmp / "t.table", text.replace("{tmp}", str(tmp)))

    return setup


YADE = [str(BIN / "yade"), "-n", "-x"]
COMPACT, DISINTEGRATE = (
    str(PROJECT_ROOT / "yade_scripts/compact.py"),
    str(PROJECT_ROOT / "yade_scripts/disintegrate.py"),
)
CHECK = [str(BIN / "yade-batch"), "--check-only", "{tmp}/t.table"]
DOE = [PY, "-m", "doe", "run", "{tmp}/spec.toml", "--out", "{tmp}/sweep", "--quiet"]
REPORT = [PY, "-m", "analysis.report"]
CHAR = [PY, "-m", "swelling.characterise"]

CASES = [
    # run folders
    Case("finished-compaction", "run folders", "compaction into a finished run folder", YADE + [COMPACT],
         setup=_finished("compaction"), table={**TINY_COMPACT, "out": "'{tmp}/old'"}, must_say="finished run"),
    Case("overwrite-compaction", "run folders", "the same with overwrite=1 (moved aside)", YADE + [COMPACT],
         expect="runs", setup=_finished("compaction"), table={**TINY_COMPACT, "out": "'{tmp}/old'", "overwrite": "1"}),
    Case("finished-disintegration", "run folders", "disintegration into a finished run folder", YADE + [DISINTEGRATE],
         setup=lambda t: (_finished("compaction")(t), _finished("disintegration")(t / "d")),
         table={"state": "'{tmp}/old'", "out": "'{tmp}/d/old'"}, must_say="finished run"),
    Case("overwrite-and-resume", "run folders", "overwrite=1 with resume=1", YADE + [COMPACT],
         table={**TINY_COMPACT, "out": "'{tmp}/new'", "overwrite": "1", "resume": "1"}, must_say="one of them"),
    Case("out-number", "run folders", "out = 5", YADE + [COMPACT], table={"out": "5"}, must_say="expected a path"),
    Case("out-under-file", "run folders", "out inside a file", YADE + [COMPACT],
         setup=lambda t: _write(t / "f", SECRET), table={"out": "'{tmp}/f/run'"}, must_say="cannot be created"),
    Case("out-unwritable", "run folders", "out under /proc", YADE + [COMPACT], table={"out": "'/proc/none/run'"},
         must_say="cannot be created"),
    # tables given to the scripts (YADE's reader would fail first)
    Case("table-unknown-column", "tables", "unknown column (script)", YADE + [COMPACT], table={"bogus": "1"},
         must_say="not a parameter"),
    Case("table-unquoted-path", "tables", "unquoted path (script)", YADE + [COMPACT], table={"out": "runs/x"},
         must_say="not a literal"),
    Case("table-expression", "tables", "an expression as a value (script)", YADE + [COMPACT],
         table={"seed": "__import__('os').getpid()"}, must_say="not a literal"),
    Case("table-short-row", "tables", "row shorter than its heading (script)", YADE + [COMPACT],
         setup=_table_file("description formulation seed\nt 'PH101_e22'\n"), env={"YADE_BATCH": "{tmp}/t.table:2"},
         must_say="values for 3 columns"),
    Case("table-out-of-range", "tables", "pressure = -5 (script)", YADE + [COMPACT], table={"pressure": "-5"},
         must_say="pressure"),
    Case("batch-unknown-column", "tables", "unknown column (bin/yade-batch)", CHECK + [COMPACT],
         setup=_table_file("description bogus\nt 1\n"), must_say="not a parameter"),
    Case("batch-repeat-first", "tables", "'=' on the first row (bin/yade-batch)", CHECK + [COMPACT],
         setup=_table_file("description seed\nt =\n"), must_say="repeats the line above"),
    Case("batch-no-description", "tables", "values with '/' and no description (bin/yade-batch)", CHECK + [COMPACT],
         setup=_table_file("out\n'runs/x'\n"), must_say="description column"),
    Case("batch-finished-out", "tables", "a line whose out holds a finished run (bin/yade-batch)", CHECK + [COMPACT],
         setup=lambda t: (_finished("compaction")(t), _table_file("description out\nt '{tmp}/old'\n")(t)),
         must_say="holds a finished run"),
    Case("batch-bad-disintegration", "tables", "end_time = -1 for a state made later (bin/yade-batch)",
         CHECK + [DISINTEGRATE], setup=_table_file("description state end_time\nt '{tmp}/later' -1\n"),
         must_say="end_time"),
    # states and manifests
    Case("state-empty", "states", "empty state.xml (manifest before checksums)", YADE + [DISINTEGRATE],
         setup=_finished("compaction", state=""), table={"state": "'{tmp}/old'", "out": "'{tmp}/d'"},
         must_say="cannot be loaded"),
    Case("state-garbage", "states", "garbage state.xml", YADE + [DISINTEGRATE],
         setup=_finished("compaction", state=SECRET + "\x00"), table={"state": "'{tmp}/old'", "out": "'{tmp}/d'"},
         must_say="cannot be loaded"),
    Case("state-checksum", "states", "state.xml changed after its manifest", YADE + [DISINTEGRATE],
         setup=_finished_with_checksums, table={"state": "'{tmp}/old'", "out": "'{tmp}/d'"},
         must_say="another size"),
    Case("manifest-no-parameters", "states", "compaction manifest without parameters", YADE + [DISINTEGRATE],
         setup=_finished("compaction", with_parameters=False), table={"state": "'{tmp}/old'", "out": "'{tmp}/d'"},
         must_say="no parameters"),
    Case("state-missing", "states", "state folder that does not exist", YADE + [DISINTEGRATE],
         table={"state": "'{tmp}/none'"}, must_say="no such folder"),
    # report inputs
    Case("report-not-a-run", "reports", "a folder that is not a run", REPORT + ["{tmp}/photos"], setup=_not_a_run,
         must_say="not a run folder"),
    Case("report-truncated", "reports", "a run whose time series lost rows", REPORT + ["{tmp}/run", "--no-voxels"],
         expect="warns", setup=_truncated_run, must_say="WARNING"),
    Case("report-garbage", "reports", "a garbage timeseries.csv", REPORT + ["{tmp}/run", "--no-voxels"],
         setup=_garbage_timeseries, must_say="timeseries.csv"),
    # DoE
    Case("doe-workers-negative", "DoE", "--workers -1", DOE + ["--workers", "-1"], setup=_spec({}),
         must_say="allowed 1 to 64"),
    Case("doe-workers-zero", "DoE", "--workers 0", DOE + ["--workers", "0"], setup=_spec({}),
         must_say="allowed 1 to 64"),
    Case("doe-too-large", "DoE", "a design of 600 points", DOE,
         setup=_spec({"eps0_pct = [15, 22]": "eps0_pct = [" + ", ".join(str(10 + k / 10) for k in range(150)) + "]",
                      "c_ccs_pct = [0, 5]": "c_ccs_pct = [0, 2, 5, 8]"}), must_say="--allow-large"),
    Case("doe-dis-text", "DoE", "[disintegration] end_time = \"many\"", DOE,
         setup=_spec({"end_time = 0.4 ": 'end_time = "many" '}), must_say="end_time"),
    Case("doe-dis-negative", "DoE", "[disintegration] radius_step = -0.04", DOE,
         setup=_spec({"radius_step = 0.04 ": "radius_step = -0.04 "}), must_say="radius_step"),
    Case("doe-prior-climbs", "DoE", "prior = ../../../../etc/passwd", DOE,
         setup=_spec({f'prior = "{PROJECT_ROOT}/params/doe/tiny_prior.csv"': 'prior = "../../../../etc/passwd"'}),
         must_say="prior"),
    Case("doe-prior-secret", "DoE", "prior = a file that is not a prior", DOE,
         setup=_spec({f'prior = "{PROJECT_ROOT}/params/doe/tiny_prior.csv"': 'prior = "secret.csv"'}),
         must_say="prior"),
    # characterisation
    Case("char-fps-inf", "characterisation", "--fps inf", CHAR + ["v.tif", "--fps", "inf", "--out", "{tmp}/c"],
         must_say="--fps"),
    Case("char-fps-nan", "characterisation", "--fps nan", CHAR + ["v.tif", "--fps", "nan", "--out", "{tmp}/c"],
         must_say="--fps"),
    Case("char-no-video", "characterisation", "a video that does not exist",
         CHAR + ["none.mp4", "--fps", "2", "--pixel-size", "1", "--density", "1500", "--out", "{tmp}/c"],
         must_say="no such file"),
]  # fmt: skip


def _files(root: Path) -> dict:
    return {str(p.relative_to(root)): p.stat().st_size for p in root.rglob("*") if p.is_file()}


def run_case(case: Case, workroot: Path) -> dict:
    tmp = workroot / case.id
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    if case.setup:
        case.setup(tmp)
    env = {k: v.replace("{tmp}", str(tmp)) for k, v in case.env.items()}
    if case.table is not None:
        _write(tmp / "case.table", _table_text({k: v.replace("{tmp}", str(tmp)) for k, v in case.table.items()}))
        env["YADE_BATCH"] = f"{tmp / 'case.table'}:2"
    before = _files(tmp)
    argv = [a.replace("{tmp}", str(tmp)).replace("{root}", str(PROJECT_ROOT)) for a in case.argv]
    t0 = time.time()
    res = subprocess.run(argv, cwd=tmp, env={**os.environ, **env}, capture_output=True, text=True, timeout=600)
    wall = time.time() - t0
    out = res.stdout + res.stderr
    after = _files(tmp)
    written = sorted(k for k in after if k not in before or after[k] != before[k])
    errors = [ln for ln in out.splitlines() if ln.lower().startswith(("error", "python -m", "swelling.characterise"))]
    warned = any(ln.startswith("WARNING") for ln in out.splitlines())
    problems = []
    if "Traceback" in out:
        problems.append("traceback")
    if SECRET in out:
        problems.append("echoes a refused file")
    if case.expect == "refused":
        if res.returncode != 2:
            problems.append(f"exit {res.returncode}")
        if len(errors) != 1:
            problems.append(f"{len(errors)} error lines")
        if written:
            problems.append(f"wrote {written[0]}")
    elif res.returncode != 0:
        problems.append(f"exit {res.returncode}")
    if case.expect == "warns" and not warned:
        problems.append("no warning")
    if case.must_say and case.must_say not in out:
        problems.append(f"does not say {case.must_say!r}")
    message = (errors or [ln for ln in out.splitlines() if ln.startswith("WARNING")] or [""])[-1]
    return {
        "case": case.id,
        "class": case.klass,
        "input": case.what,
        "expected": case.expect,
        "exit": res.returncode,
        "wall_s": round(wall, 1),
        "outcome": "clean" if not problems else "NOT clean: " + "; ".join(problems),
        "message": message.replace(str(tmp), "<tmp>")[:160],
    }


GUARANTEES = """\
## What is guaranteed

- **Run folders are owned.** A run (compaction, disintegration) takes its folder with `runfolder.lock.take_folder`
  before it writes anything: a `.lock` (host, PID, process start time, token) keeps a second writer out (exit 2),
  a lock whose process has gone is taken over and logged, a folder that holds a finished run is refused (exit 2,
  untouched) unless `overwrite=1`, which first renames the whole folder to `<out>.replaced-<UTC time>`, and a folder
  that cannot be created or written is one error line. Campaigns that rerun changed parameters pass `overwrite=1`.
- **Outputs are published as a set.** Every file is written atomically; a run's `manifest.json` is written last and
  names the SHA-256 and size of every output (`runfolder.manifest.publish_manifest`). A folder whose named files are
  missing or differ is not finished for any reuse (campaigns, benches, DoE, demo), and a compact that fails its
  checksums is refused as a disintegration's `state` before anything is written.
- **Checkpoints are verified.** Disintegrations checkpoint every `checkpoint_every` updates, compactions every
  `checkpoint_every_s` of wall time; each checkpoint is assembled aside, carries checksums of its files, and the
  previous one is kept. `resume=1` takes the newest checkpoint that passes its checks, logs any it passes over, and
  refuses parameters that would change what the run computes.
- **One error path.** Every failure a user can cause ends in one line naming file, key, value and what is allowed,
  with exit 2, before any simulation starts: run parameters (validated from their one declaration), yade-batch
  tables (read by YADE's rules and checked by the project before YADE's reader, `params.batch_table`, both in
  `bin/yade-batch` and in the scripts themselves), parameter files, DoE specs (every `[disintegration]` value too),
  characterisation flags, report folders. No error quotes the content of a file it refused.
- **Paths and limits.** A DoE spec's relative paths are looked up in its folder, then the project, and may not climb
  out of both; designs above 500 points need `--allow-large`; `--workers` is 1-64.
- **Signals.** SIGINT and SIGTERM end a DoE sweep within seconds on every backend (local threads, Dask, yade-batch):
  the YADE processes are ended, the running points are queued again as interrupted, the exit code is 130 and the
  same command resumes. A YADE child dies with the Python process that started it (`PR_SET_PDEATHSIG`), a yade-batch
  started by the DoE or the calibration dies with its driver, and each yade-batch job ends when its yade-batch has
  gone (the launcher's watchdog: yade-batch starts jobs with `os.system`).
- **Loopback only.** YADE binds its Python prompt (9000+) and XMLRPC server (21000+), yade-batch its status page
  (9080+), to all interfaces. The README's commands use `bin/yade` and `bin/yade-batch`, which rebind every server
  to 127.0.0.1 (`launch/loopback.py`); every project driver starts YADE through the same launcher, and the Dask
  cluster listens on 127.0.0.1. yade-batch's job logs go under `runs/yade-batch/<table>/`, not into `yade_scripts/`.

## How it is tested

- `tests/test_run_ownership.py`: two writers, stale locks, finished folders refused or moved aside, unusable
  folders, manifests that vouch for their outputs, corrupted checkpoints of each kind passed over.
- `tests/test_compaction_yade.py`, `tests/test_disintegration_yade.py`: the same through YADE (a second writer, a
  finished folder, overwrite, a killed compaction resumed from its checkpoint, a disintegration killed and resumed,
  unreadable states).
- `tests/test_batch_table.py`: hostile yade-batch tables through `bin/yade-batch` and through the scripts.
- `tests/test_fuzz_configs.py`, `tests/test_fuzz_inputs.py`: property-based (hypothesis), about 820 drawn inputs per
  `make test` (150 for each of four run-parameter and parameter-file properties, 60 for each of three DoE-spec,
  table and characterisation properties, 40 report folders), each ending in a result or the entry point's own
  one-line error.
- `tests/test_doe_yade.py`: SIGINT and SIGTERM to a sweep (exit 130 within 10 s, no YADE left, resume completes);
  a broken point isolated; loopback sockets of the yade-batch and Dask backends.
- `tests/test_documented_commands.py`, `tests/test_calibration.py`: every listening socket of `bin/yade` (a
  compaction and a disintegration), `bin/yade-batch` and the calibration, polled while they run, is on loopback;
  yade-batch's jobs end when it is killed.

## Limits (known, not closed)

- The catalogue below is the project's own: 35 cases in six classes, re-run by `make reliability`. The 138 cases
  of the probe that opened issue 23 are not in the repository, so they are not re-run one by one; each class it
  named has tests above.
- A resumed compaction is not bit-identical to an uninterrupted one (YADE rebuilds its collider on load; on 600
  spheres: the same DEM steps, in-tablet porosity 19.87 % against 19.82 %). A resumed disintegration is.
- Ctrl-C and SIGTERM end the validation campaigns, the calibration, the demo and the benches within seconds too
  (`launch.process.interrupt_on_signals`: the YADE processes first, then the driver); they resume from their run
  folders, but only the DoE marks in its own files which points were interrupted.
- Files a run writes after its manifest (the report, `analysis/`) are not named by the manifest; checkpoints carry
  their own checksums.
"""


def document(rows: pd.DataFrame, when: str, commit: str, load: float) -> str:
    clean = int((rows["outcome"] == "clean").sum())
    by_class = rows.groupby("class", sort=False)["outcome"].apply(lambda s: f"{(s == 'clean').sum()}/{len(s)}")
    lines = [
        "# Reliability: bad input, run folders, signals, exposure",
        "",
        "Generated by `make reliability` (`python -m benchmarks.reliability`); the catalogue of measured cases is also "
        "in `docs/validation/reliability.csv`.",
        "",
        GUARANTEES,
        "## Measured: hostile cases through the entry points",
        "",
        f"Run on {when} at commit {commit[:12]} (1-minute load {load:.2f} at the start): {clean} of {len(rows)} cases "
        "clean. By class: " + ", ".join(f"{k} {v}" for k, v in by_class.items()) + ".",
        "A case is clean when its expectation holds: `refused` means exit 2, exactly one error line, no traceback, "
        "nothing written in its folder and no content of a refused file in the output; `runs` exit 0; `warns` exit 0 "
        "with a warning line. Paths are shown as `<tmp>`.",
        "",
        md_table(rows[["case", "class", "input", "expected", "exit", "outcome", "message"]]),
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.reliability", description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", help="case ids (default: all)")
    ap.add_argument("--no-write", action="store_true", help="print the table, write nothing under docs/")
    args = ap.parse_args(argv)
    cases = [c for c in CASES if not args.only or c.id in args.only]
    load = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory(prefix="hostile_") as work:
        for k, case in enumerate(cases, 1):
            row = run_case(case, Path(work))
            rows.append(row)
            print(f"[{k:2d}/{len(cases)}] {row['case']:26s} {row['outcome']}  ({row['wall_s']} s)", flush=True)
    table = pd.DataFrame(rows)
    if args.no_write or args.only:
        print(table.to_string())
        return 0 if (table["outcome"] == "clean").all() else 1
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    commit = git_commit()
    write_csv(SECTIONS / "reliability.csv", table)
    write_json(SECTIONS / "reliability.json", {"measured_utc": when, "git_commit": commit, "load_1min": load})
    path = write_text(PROJECT_ROOT / "docs" / "reliability.md", document(table, when, commit, load))
    print(f"wrote {path}")
    return 0 if (table["outcome"] == "clean").all() else 1


if __name__ == "__main__":
    sys.exit(main())
