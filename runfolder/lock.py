"""Ownership of a run folder: one live process writes it at a time.

``RunLock(folder).acquire()`` creates ``<folder>/.lock`` exclusively (``O_CREAT | O_EXCL``) holding the
owner's host, PID, process start time and a random token.  A second writer finds the lock held by a
live process (same host, the PID alive with the same start time, read from ``/proc``) and gets
:class:`RunFolderBusy`; a lock left by a process that has died (or whose PID now belongs to another
process) is stale and is taken over, which :meth:`RunLock.acquire` reports.  ``release()`` removes the
lock only if it is still this owner's.

:func:`take_folder` is how a run claims its folder before it writes anything: a folder that already
holds a finished run (its ``manifest.json``) is refused with :class:`RunFolderFinished`, or, with
``overwrite``, moved aside whole to ``<name>.replaced-<UTC time>`` (one rename: nothing of the old run
is lost or mixed with the new one) before the lock is taken.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
import uuid
from pathlib import Path

from .manifest import MANIFEST

LOCK_NAME = ".lock"


class RunFolderError(RuntimeError):
    """The run folder cannot take this run (the message says why and what is allowed)."""


class RunFolderBusy(RunFolderError):
    """Another live process owns the run folder."""


class RunFolderFinished(RunFolderError):
    """The run folder holds a finished run, and replacing it was not asked for."""


class RunFolderUnusable(RunFolderError):
    """The run folder cannot be created or written (no such parent, no permission, a file in the way)."""


def process_start_time(pid: int) -> int | None:
    """Start time of a process in clock ticks since boot (``/proc/<pid>/stat`` field 22), or None if none runs."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # the command name (field 2) is in parentheses and may hold spaces: split after its closing one
    fields = stat[stat.rindex(")") + 2 :].split()
    return int(fields[19])


def _alive(owner: dict) -> bool:
    if owner.get("host") != socket.gethostname():
        return True  # another machine's process: cannot be checked from here, so it counts as alive
    pid = owner.get("pid")
    return isinstance(pid, int) and process_start_time(pid) == owner.get("start")


def _busy(folder, held: dict) -> RunFolderBusy:
    return RunFolderBusy(
        f"{folder}: another process (pid {held.get('pid')} on {held.get('host')}) "
        "is writing this run folder; allowed: wait for it to finish, or another out"
    )


class RunLock:
    """The lock of one run folder (see the module docstring)."""

    def __init__(self, folder):
        self.path = Path(folder) / LOCK_NAME
        self.owner = {
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "start": process_start_time(os.getpid()),
            "token": uuid.uuid4().hex,
        }

    def _read(self) -> dict:
        try:
            owner = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}
        return owner if isinstance(owner, dict) else {}

    def acquire(self) -> str | None:
        """Take the lock; returns a note if a stale lock was taken over, else None.

        Raises
        ------
        RunFolderBusy
            A live process holds it.
        """
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(self.owner)
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            held = self._read()
            if held and _alive(held):
                raise _busy(self.path.parent, held) from None
            tmp = self.path.with_name(f"{LOCK_NAME}.{self.owner['token']}")
            tmp.write_text(text)
            os.replace(tmp, self.path)
            if self._read().get("token") != self.owner["token"]:  # another process took it over at the same time
                raise RunFolderBusy(f"{self.path.parent}: another process took over its stale lock") from None
            return f"took over the stale lock of pid {held.get('pid')} (no longer running)"
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        return None

    def release(self) -> None:
        """Remove the lock if this owner still holds it."""
        if self._read().get("token") == self.owner["token"]:
            self.path.unlink(missing_ok=True)

    def __enter__(self):
        self.acquire()
        return self

    def __exit__(self, *exc):
        self.release()


def set_aside(folder, clock=time.time) -> Path:
    """Rename ``folder`` to ``<name>.replaced-<UTC time>`` beside it (``-2``, ``-3``, ... if taken); the new path."""
    folder = Path(folder)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(clock()))
    for k in range(1, 1000):
        dest = folder.with_name(f"{folder.name}.replaced-{stamp}" + (f"-{k}" if k > 1 else ""))
        if not dest.exists():
            os.rename(folder, dest)  # atomic on one file system; fails rather than merge into an existing folder
            return dest
    raise FileExistsError(f"{folder}: no free name to move it aside to")  # pragma: no cover


def take_folder(folder, overwrite: bool = False, reopen: bool = False) -> tuple[RunLock, list[str]]:
    """Claim ``folder`` for a new run before anything is written into it.

    Parameters
    ----------
    folder : path-like
        The run folder (created if missing).
    overwrite : bool
        Replace a finished run found there: it is moved aside first (:func:`set_aside`).
    reopen : bool
        Continue the finished run found there (a disintegration's ``extend``): it is neither refused nor moved.

    Returns
    -------
    lock : RunLock
        Held; release it when the run ends.
    notes : list of str
        What was done (old run moved aside, stale lock taken over), for the run's log.

    Raises
    ------
    RunFolderFinished
        A finished run is there and ``overwrite`` is false.
    RunFolderBusy
        A live process writes the folder.
    RunFolderUnusable
        It cannot be created or written.
    """
    folder = Path(folder)
    notes = []
    if (folder / MANIFEST).exists() and not reopen:
        if not overwrite:
            raise RunFolderFinished(
                f"{folder}: a finished run is already there; allowed: another out, "
                f"or overwrite=1 (moves the finished run aside to {folder.name}.replaced-<UTC time>)"
            )
        held = RunLock(folder)._read()
        if held and _alive(held):
            raise _busy(folder, held)
        notes.append(f"overwrite = 1: the finished run that was here is now {set_aside(folder)}")
    lock = RunLock(folder)
    try:
        stale = lock.acquire()
    except OSError as exc:
        raise RunFolderUnusable(
            f"{folder}: cannot be created or written ({type(exc).__name__}: {exc.strerror or exc}); "
            "allowed: a folder you can write (its parent must exist or be creatable)"
        ) from None
    if stale:
        notes.append(f"run folder lock: {stale}")
    return lock, notes


@contextlib.contextmanager
def owned(folder, what: str = "folder"):
    """Hold the lock of a folder that many runs write into (a DoE sweep, a calibration) while the block runs.

    Raises
    ------
    RunFolderBusy
        Another live process (a second sweep or calibration) holds it.
    """
    lock = RunLock(folder)
    try:
        note = lock.acquire()
    except RunFolderBusy as exc:
        raise RunFolderBusy(f"{what} {exc}") from None
    try:
        yield note
    finally:
        lock.release()
