"""Progress of a sweep: a bar on a terminal, a few plain lines elsewhere.

On a terminal (``stream.isatty()`` and ``CI`` not set to true) one line is
redrawn in place::

    [##########..........]  52/100  done 50  failed 2  running 2  ETA 1m12s

Elsewhere (a log file, CI) a plain line is written at every tenth of the
sweep, for each failure and at the end, so a log stays short and readable.
The ETA extrapolates the rate of the runs finished by this sweep (runs
skipped because the store already had them are not counted as speed).
"""

from __future__ import annotations

import os
import sys
import time
from typing import TextIO


def _interactive(stream: TextIO) -> bool:
    if os.environ.get("CI", "").strip().lower() in ("1", "true", "yes"):
        return False
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def format_duration(seconds: float) -> str:
    """``75`` -> ``'1m15s'``; ``3725`` -> ``'1h02m'``."""
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


class Progress:
    """Reports runs done / failed / running and the ETA.

    Parameters
    ----------
    total : int
        Runs of the sweep (may be set again by :meth:`start`).
    stream : file, optional
        Where to write (default ``sys.stderr``).
    enabled : bool
        False: write nothing.
    interactive : bool or None
        Force the bar (True) or the plain lines (False); None: detect.
    width : int
        Characters of the bar.
    """

    def __init__(self, total: int = 0, *, stream: TextIO | None = None, enabled: bool = True,
                 interactive: bool | None = None, width: int = 24) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.interactive = _interactive(self.stream) if interactive is None else interactive
        self.total = total
        self.width = width
        self.skipped = 0
        self.done = self.failed = self.running = 0
        self._t0 = time.monotonic()
        self._last_draw = 0.0
        self._next_step = 1
        self._drawn = False

    def start(self, *, total: int, skipped: int = 0) -> None:
        self.total, self.skipped = total, skipped
        self._t0 = time.monotonic()
        if self.enabled and not self.interactive:
            msg = f"sweep: {total} runs"
            if skipped:
                msg += f", {skipped} already in the store, {total - skipped} to run"
            self._line(msg)

    @property
    def finished(self) -> int:
        return self.skipped + self.done + self.failed

    def eta(self) -> float | None:
        """s, estimated time to the end (None before the first run of this sweep finishes)."""
        ran = self.done + self.failed
        if ran == 0:
            return None
        rate = (time.monotonic() - self._t0) / ran
        return rate * (self.total - self.finished)

    def text(self) -> str:
        eta = self.eta()
        return (f"{self.finished:>{len(str(self.total))}}/{self.total}  done {self.skipped + self.done}  "
                f"failed {self.failed}  running {self.running}  ETA {format_duration(eta) if eta is not None else '?'}")

    def update(self, *, done: int, failed: int, running: int) -> None:
        self.done, self.failed, self.running = done, failed, running
        if not self.enabled:
            return
        if self.interactive:
            now = time.monotonic()
            # Redraw at most ~10 times a second: a fast sweep must not be slowed by its bar.
            if now - self._last_draw >= 0.1 or self.finished == self.total:
                self._last_draw = now
                frac = self.finished / self.total if self.total else 1.0
                full = int(frac * self.width)
                bar = "#" * full + "." * (self.width - full)
                self.stream.write(f"\r[{bar}] {self.text()}\x1b[K")
                self.stream.flush()
                self._drawn = True
        else:
            tenth = int(10 * self.finished / self.total) if self.total else 10
            if tenth >= self._next_step and self.done + self.failed > 0:
                self._next_step = tenth + 1
                self._line(f"sweep: {self.text()}")

    def note(self, message: str) -> None:
        """A message that must not be overdrawn by the bar (e.g. a failure)."""
        if not self.enabled:
            return
        if self.interactive and self._drawn:
            self.stream.write("\r\x1b[K")
        self._line(message)
        self._drawn = False

    def close(self) -> None:
        if not self.enabled:
            return
        elapsed = format_duration(time.monotonic() - self._t0)
        if self.interactive:
            if self._drawn:
                self.stream.write("\n")
        self._line(f"sweep finished in {elapsed}: {self.skipped + self.done} done "
                   f"({self.done} now, {self.skipped} before), {self.failed} failed, "
                   f"{self.total - self.finished} not run")

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()
