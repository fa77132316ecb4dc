"""Which TCP sockets a process tree listens on (to check that nothing listens beyond loopback).

Uses psutil (in the project's venv); without it, ``ss -ltnpH`` is parsed.
"""

from __future__ import annotations

import ipaddress
import re
import subprocess
import threading
import time


def process_tree(pid: int) -> set[int]:
    """``pid`` and all its descendants."""
    try:
        import psutil

        p = psutil.Process(pid)
        return {pid} | {c.pid for c in p.children(recursive=True)}
    except ImportError:  # pragma: no cover - psutil is in requirements.lock
        out = subprocess.run(["ps", "-e", "-o", "pid=,ppid="], capture_output=True, text=True).stdout
        kids: dict[int, list[int]] = {}
        for line in out.splitlines():
            a, b = (int(x) for x in line.split())
            kids.setdefault(b, []).append(a)
        tree, todo = set(), [pid]
        while todo:
            q = todo.pop()
            tree.add(q)
            todo += kids.get(q, [])
        return tree
    except Exception:  # noqa: BLE001 - the process is gone
        return set()


def listening(pids) -> list[tuple[int, str, int]]:
    """``(pid, address, port)`` of every listening TCP socket of the given processes."""
    pids = set(pids)
    try:
        import psutil

        return sorted(
            (c.pid, c.laddr.ip, c.laddr.port)
            for c in psutil.net_connections(kind="tcp")
            if c.status == psutil.CONN_LISTEN and c.pid in pids
        )
    except ImportError:  # pragma: no cover
        out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout
        res = []
        for line in out.splitlines():
            cols = line.split()
            addr, port = cols[3].rsplit(":", 1)
            for pid in re.findall(r"pid=(\d+)", line):
                if int(pid) in pids:
                    res.append((int(pid), addr.strip("[]"), int(port)))
        return sorted(res)


def is_loopback(address: str) -> bool:
    """Whether a listening address is on the loopback interface only (``0.0.0.0``, ``::``, ``*`` are not)."""
    a = address.strip("[]").split("%")[0]
    if a in ("*", ""):
        return False
    try:
        return ipaddress.ip_address(a).is_loopback
    except ValueError:
        return a == "localhost"


class ListenWatcher:
    """Poll the listening sockets of a process tree in a thread while something runs.

    Parameters
    ----------
    root_pid : int
        Top of the tree (e.g. the yade-batch process, or this process for a Dask LocalCluster).
    interval : float
        Seconds between polls.

    Attributes
    ----------
    seen : set of (pid, address, port)
        Every listening socket observed.
    """

    def __init__(self, root_pid: int, interval: float = 0.5):
        self.root_pid = root_pid
        self.interval = interval
        self.seen: set = set()
        self.polls = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self):
        while not self._stop.is_set():
            self.poll()
            self._stop.wait(self.interval)

    def poll(self):
        self.seen |= set(listening(process_tree(self.root_pid)))
        self.polls += 1

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=5)
        return False

    def exposed(self) -> list:
        """Observed sockets that listen beyond loopback."""
        return sorted(s for s in self.seen if not is_loopback(s[1]))


def wait_until(cond, timeout: float, interval: float = 0.2) -> bool:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if cond():
            return True
        time.sleep(interval)
    return False
