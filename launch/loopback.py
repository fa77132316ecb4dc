"""Run YADE or yade-batch with every server socket they open bound to 127.0.0.1.

Measured on Debian's YADE 2023.02a (``tests/test_doe_yade.py``): each ``yade`` process
binds its Python prompt (port 9000+) and its XMLRPC info server (21000+) to ``''`` - all
interfaces - although it prints "localhost" (``yade/remote.py``: ``ThreadingTCPServer((host,
port))`` with ``host=''``, ``SimpleXMLRPCServer(('', port))``); ``yade-batch`` binds its HTTP
status server (9080+) the same way (``HTTPServer(('', port), ...)``).  None has an option to
turn this off.  This launcher patches ``socketserver.TCPServer.server_bind`` (the base of all
three) so that an empty or wildcard host becomes 127.0.0.1, then executes the real program
in the same interpreter.  For yade-batch it also makes every job run through this launcher
(``--executable``), so the jobs' prompts are on loopback too, and each job ends when its
yade-batch has gone (yade-batch starts jobs with ``os.system``; killed, it would leave them
running).  Everything still works locally (http://127.0.0.1:9080/ shows the batch status).

Usage, with the interpreter YADE runs on (stdlib only; nothing of the project is imported)::

    /usr/bin/python3.11 launch/loopback.py yade -n -x script.py
    /usr/bin/python3.11 launch/loopback.py yade-batch -j 2 --log 'logs/@.log' TABLE script.py

``DOE_YADE`` / ``DOE_YADE_BATCH`` override the programs (default ``/usr/bin/yade-double``,
``/usr/bin/yade-batch``).
"""

import builtins
import os
import runpy
import shlex
import socket
import socketserver
import sys

PROGRAMS = {
    "yade": os.environ.get("DOE_YADE", "/usr/bin/yade-double"),
    "yade-batch": os.environ.get("DOE_YADE_BATCH", "/usr/bin/yade-batch"),
}
WILDCARD = ("", "0.0.0.0", "::")

_server_bind = socketserver.TCPServer.server_bind


def loopback_server_bind(self):
    """``TCPServer.server_bind`` that replaces a wildcard host by the loopback address."""
    addr = self.server_address
    if isinstance(addr, tuple) and addr and addr[0] in WILDCARD:
        host = "::1" if self.address_family == socket.AF_INET6 else "127.0.0.1"
        self.server_address = (host,) + tuple(addr[1:])
    return _server_bind(self)


BATCH_ENV = "LOOPBACK_BATCH_PARENT"  # "<pid>:<start time>" of the yade-batch a job belongs to


def _start_time(pid: int):
    try:
        stat = open(f"/proc/{pid}/stat").read()
    except OSError:
        return None
    return stat[stat.rindex(")") + 2 :].split()[19]


def _exit_with_batch(pid: int, start: str) -> None:
    """A yade-batch job ends when its yade-batch has gone (killed, or its driver killed): yade-batch starts
    jobs through ``os.system``, so nothing else would stop them."""
    import threading
    import time

    def watch():
        while _start_time(pid) == start:
            time.sleep(1.0)
        sys.stderr.write(f"[loopback] yade-batch (pid {pid}) has gone: this job ends too\n")
        os._exit(143)

    threading.Thread(target=watch, daemon=True, name="batch-watch").start()


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in PROGRAMS:
        sys.stderr.write(f"usage: {sys.executable} {sys.argv[0]} {{yade,yade-batch}} [args...]\n")
        return 2
    target, args = argv[0], argv[1:]
    socketserver.TCPServer.server_bind = loopback_server_bind
    if target == "yade-batch":
        os.environ[BATCH_ENV] = f"{os.getpid()}:{_start_time(os.getpid())}"  # inherited by its jobs
    elif os.environ.get(BATCH_ENV):
        pid, _, start = os.environ.pop(BATCH_ENV).partition(":")
        if pid.isdigit():
            _exit_with_batch(int(pid), start)
    if target == "yade-batch" and not any(a == "--executable" or a.startswith("--executable=") for a in args):
        # each job is started by os.system(command): run it through this launcher as well
        me = f"{shlex.quote(sys.executable)} {shlex.quote(os.path.realpath(__file__))} yade"
        args = ["--executable", me] + args
    sys.argv = [PROGRAMS[target]] + args
    # as a real script: yade's __init__ does `__builtins__.collider = ...` in __main__'s
    # namespace, which needs the builtins module there (exec would insert its dict instead)
    runpy.run_path(PROGRAMS[target], init_globals={"__builtins__": builtins}, run_name="__main__")
    return 0


if __name__ == "__main__":
    sys.exit(main())
