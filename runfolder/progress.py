"""Progress of long work: the one log of percent done and ETA (runs, calibrations, sweeps)."""

from __future__ import annotations

import time


class ProgressLog:
    """Line-buffered run log with percent done and ETA, appended beside the outputs.

    The ETA extrapolates the progress made *by this process*: a run resumed
    at 80 % has its remaining time estimated from its own rate since the
    resume, not from the 80 % it inherited (which would make the ETA far too
    short).

    Parameters
    ----------
    path : path-like
        Log file; opened for appending, so a resumed run continues it.
    clock : callable, optional
        Returns the wall time [s] (``time.time``; tests pass a fake clock).
    echo : bool
        Print each line to stdout too.

    A caller that knows its remaining time better (a sweep: queued points times their mean wall
    time) passes it as ``eta_s``; otherwise the ETA is extrapolated from ``fraction``.
    """

    ESTIMATE = "estimate"

    def __init__(self, path, clock=time.time, echo=True):
        self.fh = open(path, "a", buffering=1)
        self.echo = echo
        self.clock = clock
        self.t0 = clock()
        self.first = None  # baseline (elapsed [s], fraction [-]) of the ETA

    def eta_s(self, elapsed, fraction):
        """Remaining wall time [s] at ``fraction`` done, or None while it cannot be estimated.

        The baseline is the first progress this process reported; a fresh run
        (first fraction <= 5 %) is measured from its start instead.
        """
        if self.first is None:
            self.first = (0.0, 0.0) if fraction <= 0.05 else (elapsed, fraction)
        e0, f0 = self.first
        if fraction <= f0 or elapsed <= e0:
            return None
        return (elapsed - e0) * (1.0 - fraction) / (fraction - f0)

    def __call__(self, msg, fraction=None, eta_s=ESTIMATE):
        """Log ``msg``; with ``fraction`` done (0..1) also percent and ETA (``eta_s`` [s], None: unknown)."""
        elapsed = self.clock() - self.t0
        text = f"[{elapsed:8.1f} s] {msg}"
        if fraction is not None and fraction > 0:
            eta = self.eta_s(elapsed, fraction) if eta_s == self.ESTIMATE else eta_s
            text += f" | {100 * fraction:5.1f} % | ETA " + format_duration(eta)
        if self.echo:
            print(text, flush=True)
        self.fh.write(text + "\n")

    def close(self):
        self.fh.close()


def format_duration(seconds) -> str:
    """``"    125 s"`` below an hour, ``"2:05:00"`` above, ``"      ? s"`` for None."""
    if seconds is None:
        return "      ? s"
    if seconds < 3600:
        return f"{seconds:7.0f} s"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"
