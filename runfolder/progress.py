"""Progress of a long run: a log with percent done and ETA."""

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
    """

    def __init__(self, path, clock=time.time):
        self.fh = open(path, "a", buffering=1)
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

    def __call__(self, msg, fraction=None):
        elapsed = self.clock() - self.t0
        text = f"[{elapsed:8.1f} s] {msg}"
        if fraction is not None and fraction > 0:
            eta = self.eta_s(elapsed, fraction)
            text += f" | {100 * fraction:5.1f} % | ETA " + (f"{eta:7.0f} s" if eta is not None else "      ? s")
        print(text, flush=True)
        self.fh.write(text + "\n")

    def close(self):
        self.fh.close()
