"""A small progress bar for long campaigns: drawn on a terminal, silent otherwise."""

from __future__ import annotations

import sys
import time

from washfit.core.errors import printable

__all__ = ["Progress"]


class Progress:
    """Progress of `total` items, drawn on one line of `stream` when it is a terminal.

    Parameters
    ----------
    total : int
        Number of items. [-]
    label : str, optional
        Shown before the bar. [-]
    stream : file-like, optional
        Where to draw (default ``sys.stderr``). [-]
    enabled : bool, optional
        Force drawing on or off; by default on only when `stream` is a TTY. [-]
    """

    def __init__(self, total, label="runs", stream=None, enabled=None):
        self.total = int(total)
        self.done = 0
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled and self.total > 0
        self._t0 = time.perf_counter()
        self._last = 0.0
        self._width = 0

    def update(self, n=1, note=""):
        """Advance by `n` items and redraw (at most 10 times a second, always at the end).

        Parameters
        ----------
        n : int
            Items finished. [-]
        note : str
            Short text after the bar (e.g. the run just finished). [-]
        """
        self.done += n
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.1 and self.done < self.total:
            return
        self._last = now
        frac = min(self.done / self.total, 1.0)
        bar = "#" * round(24 * frac)
        elapsed = now - self._t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else 0.0
        line = (
            f"{self.label} [{bar:<24}] {self.done}/{self.total} "
            f"{_clock(elapsed)} elapsed, {_clock(eta)} left  {printable(note, False)[:30]}"
        )
        pad = max(self._width - len(line), 0)
        self._width = len(line)
        self.stream.write("\r" + line + " " * pad)
        self.stream.flush()

    def close(self):
        """End the bar's line."""
        if self.enabled and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0


def _clock(seconds):
    seconds = int(seconds)
    return f"{seconds // 60}:{seconds % 60:02d}"
