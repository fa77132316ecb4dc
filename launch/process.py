"""Run a script of ``yade_scripts/`` as its own ``yade -n -x`` process with given parameters.

Parameters travel the way ``yade-batch`` passes them: a one-line table file
and ``YADE_BATCH=file:2`` in the environment, read by ``readParamsFromTable``.
Used by benchmarks, validation and the design-of-experiments drivers; YADE is
never imported into this (analysis-side) interpreter.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from runfolder.files import PROJECT_ROOT, write_text

YADE_SCRIPTS = PROJECT_ROOT / "yade_scripts"
LOOPBACK = Path(__file__).resolve().parent / "loopback.py"
YADE_PYTHON = "/usr/bin/python3.11"  # the interpreter of Debian's yade and yade-batch (their shebang)
TIMED_OUT = -9  # return code of a process killed at its time-out


_LIVE: set = set()  # the YADE processes run_script is waiting on, in any thread of this process
_LIVE_LOCK = threading.Lock()


_INTERRUPTED = threading.Event()


class Interrupted(KeyboardInterrupt):
    """The driver was asked to stop (SIGINT or SIGTERM): raised in the threads whose YADE run it ended."""


def interrupted() -> bool:
    """True once a signal caught by :func:`interrupt_on_signals` has asked the driver to stop."""
    return _INTERRUPTED.is_set()


def interrupt_on_signals() -> None:
    """For long drivers: SIGINT (Ctrl-C) and SIGTERM end every YADE process :func:`run_script` is waiting on, in
    any thread, then raise :class:`Interrupted` (a ``KeyboardInterrupt``) in the main thread."""

    def handler(signum, frame):
        _INTERRUPTED.set()
        terminate_running()  # the YADE children first: a thread pool would otherwise wait for them to finish
        raise Interrupted(f"signal {signal.Signals(signum).name}")

    def report(kind, exc, tb):  # an interruption is one line and exit 130, not a traceback
        if issubclass(kind, KeyboardInterrupt):
            sys.stderr.write(f"interrupted ({exc or 'Ctrl-C'}): finished runs are kept; the same command resumes\n")
            sys.stderr.flush()
            os._exit(130)
        previous(kind, exc, tb)

    if threading.current_thread() is threading.main_thread():  # signal handlers can only be set there
        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)
        previous = sys.excepthook
        sys.excepthook = report


def terminate_running(grace_s: float = 3.0) -> int:
    """End every YADE process group :func:`run_script` is waiting on (SIGTERM, SIGKILL after ``grace_s``).

    For a driver that is interrupted (SIGINT, SIGTERM): its worker threads wait on their YADE children, which
    run in their own sessions and do not see the terminal's Ctrl-C.  Returns how many were running.
    """
    with _LIVE_LOCK:
        procs = list(_LIVE)
    for proc in procs:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    deadline = time.time() + grace_s
    for proc in procs:
        try:
            proc.wait(timeout=max(0.0, deadline - time.time()))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    return len(procs)


class LaunchError(RuntimeError):
    """YADE cannot be started here (its interpreter or the loopback wrapper is missing)."""


def _check_installed() -> None:
    for path, what in ((YADE_PYTHON, "the interpreter of Debian's yade"), (LOOPBACK, "the loopback wrapper")):
        if not Path(path).exists():
            raise LaunchError(
                f"{path} ({what}) not found: install YADE with `make venv` (apt package yade) on Debian 12"
            )


def yade_command(script, threads: int = 1) -> list[str]:
    """``yade -n -j threads -x script`` through the loopback wrapper (a script name is taken from ``yade_scripts/``)."""
    script = Path(script) if Path(script).is_absolute() else YADE_SCRIPTS / script
    return [YADE_PYTHON, str(LOOPBACK), "yade", "-n", "-j", str(int(threads)), "-x", str(script)]


def batch_command(table, script, jobs: int, threads: int, log_format: str) -> list[str]:
    """The yade-batch command line through the loopback wrapper (every job's servers on 127.0.0.1 too)."""
    return [
        YADE_PYTHON,
        str(LOOPBACK),
        "yade-batch",
        "-j",
        str(jobs),
        "--job-threads",
        str(threads),
        "--log",
        log_format,
        "--disable-pynotify",
        str(table),
        str(script),
    ]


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
    """A finished YADE process: its return code (:data:`TIMED_OUT` if killed at the time-out),
    wall time [s], output file."""

    returncode: int
    wall_s: float
    stdout_path: Path

    @property
    def timed_out(self) -> bool:
        return self.returncode == TIMED_OUT


def die_with_parent():  # pragma: no cover - runs in the child between fork and exec
    """Linux: the child (YADE, yade-batch) gets SIGTERM when the Python process that started it dies
    (``preexec_fn`` of ``subprocess.Popen``)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except OSError:
        pass


def run_script(script: str, params: dict, workdir, threads: int | None = None, timeout: float | None = None) -> YadeRun:
    """Run ``yade -n -j threads -x yade_scripts/<script>`` with ``params``; output goes to ``workdir/yade.out``.

    The one way the project starts a YADE process (validation, benchmarks, demo, calibration, DoE).
    ``threads`` defaults to the run's own ``threads`` parameter (1 if it has none): YADE fixes its
    thread count at start-up (``-j``), so the parameter only takes effect through the launcher.

    The process runs in ``workdir``: give paths in ``params`` (e.g. ``out``) as absolute paths.
    It is started through ``launch/loopback.py``, so the Python prompt and XMLRPC server every
    yade process opens listen on 127.0.0.1 rather than on all interfaces.  It runs in its own
    process group and dies with its parent; at ``timeout`` [s] the group is killed and the
    return code is :data:`TIMED_OUT`.

    Raises
    ------
    LaunchError
        YADE's interpreter or the loopback wrapper is missing.
    """
    _check_installed()
    if interrupted():  # a thread pool's queued job after Ctrl-C / SIGTERM: start nothing new
        raise Interrupted(f"{script} not started: the driver was interrupted")
    if threads is None:
        threads = int(params.get("threads", 1))
    workdir = Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    table = write_table(workdir / "params.table", params)
    env = {**os.environ, "YADE_BATCH": f"{table}:2", "OMP_NUM_THREADS": str(threads)}
    out = workdir / "yade.out"
    t0 = time.time()
    with open(out, "w") as fh:
        # a killed driver (benchmark, demo, DoE worker) must not leave its YADE run behind
        proc = subprocess.Popen(
            yade_command(script, threads),
            cwd=workdir,
            env=env,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=die_with_parent,
        )
        with _LIVE_LOCK:
            _LIVE.add(proc)
        if _INTERRUPTED.is_set():  # interrupted while it was starting: terminate_running may have missed it
            os.killpg(proc.pid, signal.SIGKILL)
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            fh.write(f"\n[launch] killed after the time-out of {timeout} s\n")
            code = TIMED_OUT
        except BaseException:  # interrupted driver: take the YADE process group down with it
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:  # already ended (terminate_running)
                pass
            proc.wait()
            raise
        finally:
            with _LIVE_LOCK:
                _LIVE.discard(proc)
    if code in (-signal.SIGTERM, -signal.SIGKILL) and _INTERRUPTED.is_set():
        raise Interrupted(f"{script} stopped: the driver was interrupted")
    return YadeRun(code, time.time() - t0, out)
