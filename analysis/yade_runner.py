"""Run a script of ``yade_scripts/`` as its own ``yade -n -x`` process with given parameters.

Parameters travel the way ``yade-batch`` passes them: a one-line table file
and ``YADE_BATCH=file:2`` in the environment, read by ``readParamsFromTable``.
Used by benchmarks, validation and the design-of-experiments drivers; YADE is
never imported into this (analysis-side) interpreter.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from .outputs import PROJECT_ROOT, write_text

YADE_SCRIPTS = PROJECT_ROOT / "yade_scripts"
LOOPBACK = PROJECT_ROOT / "doe" / "loopback.py"
YADE_PYTHON = "/usr/bin/python3.11"  # the interpreter of Debian's yade


def table_value(v) -> str:
    """A parameter as a yade-batch table cell (a Python expression without whitespace)."""
    if isinstance(v, dict):
        text = json.dumps(v, separators=(",", ":"))
    elif isinstance(v, (str, Path)):
        text = repr(str(v))
    else:
        text = repr(v)
    if any(c.isspace() for c in text):
        raise ValueError(f"table values cannot contain whitespace: {text!r}")
    return text


def write_table(path, params: dict) -> Path:
    """Write a yade-batch table with one job (header line, value line)."""
    names = list(params)
    return write_text(path, " ".join(names) + "\n" + " ".join(table_value(params[n]) for n in names) + "\n")


@dataclass
class YadeRun:
    returncode: int
    wall_s: float
    stdout_path: Path


def _die_with_parent():  # pragma: no cover - runs in the child between fork and exec
    """Linux: the YADE child gets SIGTERM when the Python process that started it dies."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except OSError:
        pass


def run_script(script: str, params: dict, workdir, threads: int | None = None, timeout: float | None = None) -> YadeRun:
    """Run ``yade -n -j threads -x yade_scripts/<script>`` with ``params``; output goes to ``workdir/yade.out``.

    ``threads`` defaults to the run's own ``threads`` parameter (1 if it has none): YADE fixes its
    thread count at start-up (``-j``), so the parameter only takes effect through the launcher.

    The process runs in ``workdir``: give paths in ``params`` (e.g. ``out``) as absolute paths.
    It is started through ``doe/loopback.py``, so the Python prompt and XMLRPC server every
    yade process opens listen on 127.0.0.1 rather than on all interfaces.
    """
    if threads is None:
        threads = int(params.get("threads", 1))
    workdir = Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    table = write_table(workdir / "params.table", params)
    env = {**os.environ, "YADE_BATCH": f"{table}:2", "OMP_NUM_THREADS": str(threads)}
    out = workdir / "yade.out"
    t0 = time.time()
    with open(out, "w") as fh:
        cmd = [YADE_PYTHON, str(LOOPBACK), "yade", "-n", "-j", str(threads), "-x", str(YADE_SCRIPTS / script)]
        # a killed driver (benchmark, demo, DoE worker) must not leave its YADE run behind
        proc = subprocess.run(cmd, cwd=workdir, env=env, stdout=fh, stderr=subprocess.STDOUT, timeout=timeout, preexec_fn=_die_with_parent)
    return YadeRun(proc.returncode, time.time() - t0, out)
