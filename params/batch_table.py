"""yade-batch tables as YADE reads them, checked against a script's declared parameters.

A table (``params/batch/*.table``, or one a user writes) is read by the rules of YADE's own reader
(``yade.utils.TableParamReader``, 2023.02a): ``#`` comments, a heading line, ``=`` repeats the value
above, a heading ending in ``!`` marks a description column, ``!NAME`` columns are environment
settings, ``*`` takes the default.  YADE then ``eval``s every value: an unquoted path fails there, in
every job, with a traceback, and an expression would run.  :func:`table_rows` refuses all of that
first, with one message naming the table, line, column and value: unknown columns, rows of another
length, values that are not Python literals, and (without a ``description`` column) values holding
``/``, which yade-batch would put into its job-log file names.  The per-script validation on top is
``campaigns.batch`` (the ``bin/yade-batch`` launcher); the scripts themselves call
:func:`check_job_table` on their line before YADE's reader runs (which ``eval`` s the values), and
:func:`explain_reader_failure` if that reader still fails.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

SPECIAL = ("description",)


class TableError(ValueError):
    """A yade-batch table a job would fail on (the message names file, line, column, value, what is allowed)."""


def read_table(path) -> tuple[list[str], dict[int, dict[str, str]]]:
    """Headings (``!`` stripped) and ``{line number: {column: raw value}}`` as YADE's reader sees them.

    Raises
    ------
    TableError
        No heading, a row of another length than the heading, or ``=`` with nothing above it.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise TableError(f"{path}: cannot be read as a text table ({type(exc).__name__})") from None
    lines = [""] + [re.sub(r"\s*#.*", "", raw) for raw in text.splitlines()]
    usable = [i for i, s in enumerate(lines) if s.strip()]
    if not usable:
        raise TableError(f"{path}: no heading line; allowed: a line of column names, then one line per job")
    headings = [h[:-1] if h.endswith("!") and len(h) > 1 else h for h in lines[usable[0]].split()]
    rows: dict[int, dict[str, str]] = {}
    previous = None
    for i in usable[1:]:
        cells = lines[i].split()
        if len(cells) != len(headings):
            raise TableError(
                f"{path}, line {i}: {len(cells)} values for {len(headings)} columns ({' '.join(headings)}); "
                "allowed: one value per column, blank-separated, no spaces inside a value"
            )
        row = {}
        for h, v in zip(headings, cells):
            if v == "=":
                if previous is None:
                    raise TableError(f"{path}, line {i}, column {h}: '=' repeats the line above, and there is none")
                v = previous[h]
            row[h] = v
        rows[i] = row
        previous = row
    return headings, rows


def table_rows(table, declared, line: int | None = None, batch: bool = True) -> dict[int, dict]:
    """``{line: {parameter: value}}`` of every job line of ``table``, values parsed as Python literals.

    Parameters
    ----------
    table : path-like
    declared : collection of str
        The parameters the script declares (``PARAMETERS.defaults``).
    line : int, optional
        Only this job line (a job checks its own line: ``YADE_BATCH=table:line``).
    batch : bool
        The table is for yade-batch, which names job logs after the values when there is no ``description``
        column (a single job started with ``YADE_BATCH`` names nothing after them).

    Raises
    ------
    TableError
        The first problem, as in the module docstring (nothing of the table's other content is quoted).
    """
    table = Path(table)
    headings, rows = read_table(table)
    for h in headings:
        if h in SPECIAL or h.startswith("!"):
            continue
        if h not in declared:
            raise TableError(
                f"{table}: column {h!r} is not a parameter of the script; allowed: "
                f"{', '.join(sorted(declared))} (and description, !ENV columns)"
            )
    if batch and "description" not in headings:  # yade-batch names each job (and its log file) by its values then
        for i, row in rows.items():
            desc = ",".join(f"{h}={v}" for h, v in row.items() if not h.startswith("!"))
            if "/" in desc:
                raise TableError(
                    f"{table}, line {i}: without a description column yade-batch names the job and its log file "
                    "after the values, and a value holding '/' makes that an unusable path (the job never "
                    "starts); allowed: add a description column (one short name per line)"
                )
    if line is not None:
        if line not in rows:
            raise TableError(f"{table}: line {line} holds no job; allowed: one of lines {sorted(rows)}")
        rows = {line: rows[line]}
    out = {}
    for i, row in rows.items():
        raw = {}
        for h, v in row.items():
            if h in SPECIAL or h.startswith("!") or v == "*":
                continue
            try:
                raw[h] = ast.literal_eval(v)
            except (ValueError, SyntaxError, MemoryError, RecursionError):
                raise TableError(
                    f"{table}, line {i}, column {h}: {v!r} is not a literal; allowed: a number, True/False, "
                    "a quoted string (paths too: 'runs/x'), a list or a {...} table"
                ) from None
        out[i] = raw
    return out


def check_job_table(yade_batch: str | None, declared) -> None:
    """Before YADE's reader ``eval``s a job's table values: check the line ``YADE_BATCH`` (``file:line``) names.

    Raises
    ------
    TableError
        The line would not be read as literals of declared parameters (nothing of YADE has run yet).
    """
    if not yade_batch:
        return
    where, _, line = yade_batch.rpartition(":")
    if not where or not line.isdigit():
        raise TableError(f"YADE_BATCH = {yade_batch!r}: allowed: <table file>:<line number>")
    if not Path(where).is_file():
        raise TableError(f"YADE_BATCH = {yade_batch!r}: no such table file")
    table_rows(where, declared, line=int(line), batch=False)


def explain_reader_failure(yade_batch: str | None, declared, exc: BaseException) -> str:
    """The one-line error for a table YADE's reader failed on (``YADE_BATCH`` = ``file:line``): the first
    problem :func:`table_rows` finds in it, else what YADE said (its first line)."""
    where = (yade_batch or "").rpartition(":")[0] or (yade_batch or "")
    if where and Path(where).is_file():
        try:
            table_rows(where, declared, batch=False)
        except TableError as err:
            return str(err)
    first = (str(exc).splitlines() or [""])[0][:160]
    return f"{where or 'YADE_BATCH'}: YADE's table reader failed ({type(exc).__name__}: {first})"
