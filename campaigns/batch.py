"""``yade-batch`` the project's way: the table checked first, job logs under ``runs/``, servers on loopback.

``bin/yade-batch [yade-batch options] TABLE yade_scripts/<script>.py`` (on YADE's interpreter,
``/usr/bin/python3.11``, with the project on ``sys.path``) does three things before yade-batch starts:

1. It reads ``TABLE`` by the rules of YADE's own reader (``yade.utils.TableParamReader``: ``#``
   comments, a heading line, ``=`` repeats the value above, ``!`` marks description columns,
   ``!NAME`` columns are environment settings, ``*`` takes the default), and checks every line the
   run would use (``-l/--lines``) against the script's declared parameters
   (``compaction.config`` / ``disintegration.config``): unknown columns, rows of another length,
   values that are not Python literals (YADE would ``eval`` them: an unquoted path fails there with a
   traceback in every job, and an expression would run), then every value's type and range, and for
   ``compact.py`` the whole validation a job would do.  The first problem ends it with one line
   naming the table, line, column, value and what is allowed, exit 2, before any job starts; the
   table's values are never echoed from anything but the cell at fault.
2. Without ``--log`` it writes the job logs to ``runs/yade-batch/<table name>/@.log`` (yade-batch's
   default, ``$.@.log``, puts them beside the script in ``yade_scripts/``).
3. It runs yade-batch through ``launch/loopback.py``, so its HTTP status server and every job's
   prompt and XMLRPC server listen on 127.0.0.1 only.

``python3.11 -m campaigns.batch --check-only TABLE SCRIPT`` does step 1 alone.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import params
from params.batch_table import TableError, read_table, table_rows

PROJECT_ROOT = Path(__file__).resolve().parent.parent
LOOPBACK = PROJECT_ROOT / "launch" / "loopback.py"
LOG_ROOT = Path(os.environ.get("PROJECT_BATCH_LOGS", PROJECT_ROOT / "runs" / "yade-batch"))  # tests point it elsewhere

# yade-batch's options that take a value (/usr/bin/yade-batch, 2023.02a), to find TABLE and SCRIPT
VALUE_OPTIONS = {
    "-j",
    "--jobs",
    "--job-threads",
    "--log",
    "--global-log",
    "-l",
    "--lines",
    "--nice",
    "--executable",
    "--gnuplot",
    "--plot-update",
    "--plot-timeout",
    "--refresh",
    "--timing",
    "--timing-output",
    "-L",
    "--libs",
}


def split_arguments(args: list[str]) -> tuple[list[str], list[str]]:
    """yade-batch's command line as (options with their values, positional arguments)."""
    opts, pos = [], []
    it = iter(args)
    for a in it:
        if a in VALUE_OPTIONS:
            opts += [a, next(it, "")]
        elif a.startswith("-") and len(pos) == 0:
            opts.append(a)
        else:
            pos.append(a)
    return opts, pos


def option_value(opts: list[str], *names: str) -> str | None:
    for k, a in enumerate(opts):
        if a in names and k + 1 < len(opts):
            return opts[k + 1]
        for n in names:
            if n.startswith("--") and a.startswith(n + "="):
                return a.split("=", 1)[1]
    return None


def selected_lines(spec: str | None, available: list[int], path: Path) -> list[int]:
    """The table lines ``-l/--lines`` picks (``2,3-5,8``), all by default."""
    if not spec:
        return available
    out = []
    for part in spec.split(","):
        try:
            a, _, b = part.partition("-")
            out += list(range(int(a), int(b or a) + 1))
        except ValueError:
            raise TableError(f"--lines {spec!r}: allowed: line numbers like 2,3-5,8") from None
    missing = [n for n in out if n not in available]
    if missing:
        raise TableError(f"{path}: --lines {spec} names line {missing[0]}, which holds no job")
    return out


def _config(script: Path):
    name = script.name
    if name == "compact.py":
        from compaction import config
    elif name == "disintegrate.py":
        from disintegration import config
    else:
        return None
    return config


def check_table(table, script) -> int:
    """Check every job line of ``table`` for ``script``; the number of jobs.

    Raises
    ------
    TableError
        The first problem found.
    """
    from params import ParameterError

    table, script = Path(table), Path(script)
    config = _config(script)
    if config is None:  # a script of someone else's: only YADE's own rules
        return len(read_table(table)[1])
    try:
        rows = table_rows(table, config.PARAMETERS.defaults)
    except TableError as exc:
        raise TableError(str(exc).replace("of the script", f"of {script.name}")) from None
    paths = [k for k, prm in config.PARAMETERS.params.items() if prm.kind == "path"]
    for i, raw in rows.items():
        source = f"{table}, line {i}"
        for k in paths:  # relative paths stay inside the folder yade-batch runs in, or the project
            v = raw.get(k)
            if isinstance(v, str) and v and not Path(v).is_absolute():
                where = (Path.cwd() / v).resolve()
                if not (where.is_relative_to(Path.cwd().resolve()) or where.is_relative_to(PROJECT_ROOT)):
                    raise TableError(
                        f"{source}, column {k}: {v!r} leads out of the working folder and the project; "
                        "allowed: a path inside them, or an absolute path"
                    )
        try:
            if script.name == "compact.py":
                cfg = config.validate(raw, source=source)
                out = Path(cfg.out)
                if (out / "manifest.json").exists() and not cfg.overwrite:
                    raise TableError(
                        f"{source}, column out: {cfg.out!r} holds a finished run, which the job would refuse; "
                        "allowed: another out, or overwrite=1 (moves the finished run aside first)"
                    )
            else:  # its state may be made by an earlier table: the declared types and ranges here
                config.PARAMETERS.check(raw)
                state = raw.get("state")
                if state and Path(state).is_dir():
                    config.validate(raw, source=source)
        except ParameterError as exc:
            msg = str(exc)
            raise TableError(msg if msg.startswith(("compaction", "disintegration")) else f"{source}: {msg}") from None
        finally:  # each row's formulation file is laid over the library for its own check only
            params.clear_formulation_file()
    return len(rows)


def main(argv=None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    check_only = "--check-only" in args
    args = [a for a in args if a != "--check-only"]
    opts, pos = split_arguments(args)
    asks_help = any(a in ("-h", "--help", "-v", "--version") for a in opts)
    if not asks_help:
        if len(pos) != 2:
            sys.stderr.write("usage: bin/yade-batch [yade-batch options] TABLE yade_scripts/SCRIPT.py\n")
            return 2
        table, script = Path(pos[0]), Path(pos[1])
        problem = None
        if not table.is_file():
            problem = f"{table}: no such table file"
        elif not script.is_file():
            problem = f"{script}: no such script; allowed: a script of yade_scripts/"
        else:
            try:
                _, rows = read_table(table)
                selected_lines(option_value(opts, "-l", "--lines"), sorted(rows), table)
                jobs = check_table(table, script)
            except TableError as exc:
                problem = str(exc)
        if problem:
            sys.stderr.write(f"ERROR: {problem}\n")
            return 2
        if check_only:
            print(f"{table}: {jobs} job line(s) for {script.name}: ok")
            return 0
        if option_value(opts, "--log") is None:
            logs = LOG_ROOT / table.stem
            logs.mkdir(parents=True, exist_ok=True)
            args = ["--log", str(logs / "@.log")] + args
            print(f"bin/yade-batch: job logs in {logs}", flush=True)
    os.execv(sys.executable, [sys.executable, str(LOOPBACK), "yade-batch", *args])
    return 0  # pragma: no cover - execv does not return


if __name__ == "__main__":
    sys.exit(main())
