"""Progress bars: of a sweep (:class:`Progress`) and of a few runs (:func:`progress_bar`).

Both draw with tqdm, and only on a terminal (``stream.isatty()`` and ``CI``
not set to true); elsewhere :func:`progress_bar` is silent and
:class:`Progress` writes a few plain lines.

On a terminal the sweep's line is redrawn in place::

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
from collections.abc import Iterable
from typing import TextIO, TypeVar

from tqdm import tqdm

T = TypeVar("T")

#: Characters of the bars, and how they look: ``[#######.........]``.
BAR_WIDTH = 24
_ASCII = ".#"


def is_interactive(stream: TextIO) -> bool:
    """Whether a bar may be drawn on ``stream``: a terminal, and not in CI (``CI`` set to true)."""
    if os.environ.get("CI", "").strip().lower() in ("1", "true", "yes"):
        return False
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def progress_bar(
    items: Iterable[T], *, total: int | None = None, stream: TextIO | None = None, enabled: bool = True
) -> tqdm:
    """A bar over ``items`` on ``stream`` (default ``sys.stderr``), silent when not :func:`is_interactive`.

    Iterate over the result as over ``items``; ``set_description_str(text)``
    labels what is running. The bar is erased when the loop ends.
    """
    stream = stream if stream is not None else sys.stderr
    return tqdm(
        items,
        total=total,
        file=stream,
        disable=not (enabled and is_interactive(stream)),
        leave=False,
        ascii=_ASCII,
        mininterval=0.1,
        bar_format=f"[{{bar:{BAR_WIDTH}}}] {{n_fmt}}/{{total_fmt}} ETA {{remaining}} {{desc}}",
    )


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

    def __init__(
        self,
        total: int = 0,
        *,
        stream: TextIO | None = None,
        enabled: bool = True,
        interactive: bool | None = None,
        width: int = BAR_WIDTH,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.interactive = is_interactive(self.stream) if interactive is None else interactive
        self.total = total
        self.width = width
        self.skipped = 0
        self.done = self.failed = self.running = 0
        self._t0 = time.monotonic()
        self._last_draw = 0.0
        self._next_step = 1
        self._bar: tqdm | None = None

    def start(self, *, total: int, skipped: int = 0) -> None:
        """Start the clock and the bar for ``total`` runs, of which ``skipped`` were already in the store."""
        self.total, self.skipped = total, skipped
        self._t0 = time.monotonic()
        if not self.enabled:
            return
        if self.interactive:
            # The counts and the ETA are ours (the ETA leaves out the runs the
            # store already had), so tqdm draws only the bar and our text.
            self._bar = tqdm(
                total=total,
                initial=skipped,
                file=self.stream,
                ascii=_ASCII,
                leave=True,
                mininterval=0.1,
                bar_format=f"[{{bar:{self.width}}}] {{desc}}",
            )
        else:
            msg = f"sweep: {total} runs"
            if skipped:
                msg += f", {skipped} already in the store, {total - skipped} to run"
            self._line(msg)

    @property
    def finished(self) -> int:
        """Runs finished: skipped, done and failed."""
        return self.skipped + self.done + self.failed

    def eta(self) -> float | None:
        """s, estimated time to the end (None before the first run of this sweep finishes)."""
        ran = self.done + self.failed
        if ran == 0:
            return None
        rate = (time.monotonic() - self._t0) / ran
        return rate * (self.total - self.finished)

    def text(self) -> str:
        """The status line: finished / total, done, failed, running, and the ETA."""
        eta = self.eta()
        return (
            f"{self.finished:>{len(str(self.total))}}/{self.total}  done {self.skipped + self.done}  "
            f"failed {self.failed}  running {self.running}  ETA {format_duration(eta) if eta is not None else '?'}"
        )

    def update(self, *, done: int, failed: int, running: int) -> None:
        """Set the counts and redraw: at most about 10 times per second, or a line per tenth of the runs when not interactive."""
        self.done, self.failed, self.running = done, failed, running
        if not self.enabled:
            return
        if self._bar is not None:
            now = time.monotonic()
            # Redraw at most ~10 times a second: a fast sweep must not be slowed by its bar.
            if now - self._last_draw >= 0.1 or self.finished == self.total:
                self._last_draw = now
                self._bar.n = self.finished
                self._bar.set_description_str(self.text(), refresh=False)
                self._bar.refresh()
        elif not self.interactive:
            tenth = int(10 * self.finished / self.total) if self.total else 10
            if tenth >= self._next_step and self.done + self.failed > 0:
                self._next_step = tenth + 1
                self._line(f"sweep: {self.text()}")

    def note(self, message: str) -> None:
        """A message that must not be overdrawn by the bar (e.g. a failure)."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(message, file=self.stream)  # clears the bar, writes, redraws it
        else:
            self._line(message)

    def close(self) -> None:
        """Close the bar and write the final line with the elapsed time."""
        if not self.enabled:
            return
        elapsed = format_duration(time.monotonic() - self._t0)
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self._line(
            f"sweep finished in {elapsed}: {self.skipped + self.done} done "
            f"({self.done} now, {self.skipped} before), {self.failed} failed, "
            f"{self.total - self.finished} not run"
        )

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()
