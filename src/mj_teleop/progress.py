"""A dependency-free progress line on stderr, shown only when stderr is a terminal."""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator
from typing import TextIO

from mj_teleop import interrupts

__all__ = ["ProgressBar"]

class ProgressBar:
    """``bar(done, total)`` redraws one ``\\r`` line; ``close()`` ends it.

    Redraws at most every ``min_interval`` seconds (and always on the last call).
    With ``counts=True`` (a sweep's points) the line also shows done / total,
    the failures passed as ``bar(done, total, failed=n)``, the rate and the ETA,
    both measured from the first call.  Without, the line shows the ETA once
    ``ETA_AFTER`` seconds have passed since the first call (a rate measured over less
    would mostly time a start-up: a compile, a model load).
    """

    #: Seconds after the first call before a plain bar shows its ETA.
    ETA_AFTER = 1.0

    WIDTH = 30

    def __init__(self, label: str, stream: TextIO | None = None, min_interval: float = 0.1,
                 counts: bool = False):
        self.label = label
        self.counts = counts
        self._start: tuple[float, int] | None = None
        self.stream = stream if stream is not None else sys.stderr
        self.min_interval = min_interval
        self._last = -1.0
        self._shown = False

    @classmethod
    def maybe(cls, label: str, counts: bool = False) -> ProgressBar | None:
        """A bar on stderr if it is a terminal, else None (nothing is printed)."""
        isatty = getattr(sys.stderr, "isatty", None)
        return cls(label, counts=counts) if isatty is not None and isatty() else None

    @classmethod
    @contextlib.contextmanager
    def context(cls, label: str | None) -> Iterator[ProgressBar | None]:
        """``with ProgressBar.context(label) as bar:`` ``maybe(label)``, closed on any exit.

        ``label`` None: no bar (``bar`` is None).
        """
        bar = cls.maybe(label) if label is not None else None
        try:
            yield bar
        finally:
            if bar is not None:
                bar.close()

    def __call__(self, done: int, total: int, failed: int | None = None) -> None:
        interrupts.raise_if_pending()
        now = time.monotonic()
        if self._start is None:
            self._start = (now, done)
        if done < total and now - self._last < self.min_interval:
            return
        self._last = now
        frac = min(1.0, done / total) if total > 0 else 1.0
        filled = int(round(frac * self.WIDTH))
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        text = f"\r{self.label} [{bar}] {100 * frac:5.1f}%"
        if self.counts:
            text += self._counts(now, done, total, failed)
        elif done < total and now - self._start[0] >= self.ETA_AFTER and done > self._start[1]:
            text += f", ETA {_clock(self._eta(now, done, total))}    "
        self.stream.write(text)
        self.stream.flush()
        self._shown = True

    def _eta(self, now: float, done: int, total: int) -> float:
        """Seconds left at the rate since the first call (which made some progress)."""
        t0, d0 = self._start
        return (total - done) * (now - t0) / (done - d0)

    def _counts(self, now: float, done: int, total: int, failed: int | None) -> str:
        t0, d0 = self._start or (now, done)
        text = f" {done}/{total}"
        if failed:
            text += f", {failed} failed"
        if now > t0 and done > d0:
            rate = (done - d0) / (now - t0)
            text += f", {rate:.3g}/s, ETA {_clock(self._eta(now, done, total))}"
        return text + " " * 4  # wipe a longer previous line

    def close(self) -> None:
        """End the line with a newline if one was drawn; a second call does nothing."""
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False


def _clock(seconds: float) -> str:
    """``seconds`` as m:ss (h:mm:ss from an hour)."""
    s = int(seconds)
    if s >= 3600:
        return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
    return f"{s // 60}:{s % 60:02d}"
