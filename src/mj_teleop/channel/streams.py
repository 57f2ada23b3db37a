"""The channel's random numbers: drawn in fixed batches from seeded streams.

Random numbers are drawn in fixed-size batches from generators seeded by
``SeedSequence([seed, _STREAM_TAG, direction])`` (direction 1: master→slave,
T1; 2: slave→master, T2), one child stream per purpose, so the outputs do not
depend on how many ticks are computed at once.  Pure numpy.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["BATCH", "NEVER", "Stream", "streams"]

STREAM_TAG = 10  # issue 10: keeps these streams apart from other users of sim.seed
#: Random numbers drawn per refill (fixed: outputs do not depend on it).
BATCH = 4096
#: A run length or a delay (ticks) that never ends (p = 0 or r = 0, an infinite tail).
NEVER = np.iinfo(np.int64).max // 4


class Stream:
    """Values from ``draw(n)``, drawn in fixed batches, handed out in any sizes."""

    __slots__ = ("_draw", "_buf", "_pos")

    def __init__(self, draw: Callable[[int], np.ndarray]):
        self._draw = draw
        self._buf = np.empty(0)
        self._pos = 0

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` values."""
        parts, need = [], n
        while need > 0:
            if self._pos == len(self._buf):
                self._buf, self._pos = self._draw(BATCH), 0
            m = min(need, len(self._buf) - self._pos)
            parts.append(self._buf[self._pos:self._pos + m])
            self._pos += m
            need -= m
        return np.concatenate(parts) if len(parts) != 1 else parts[0].copy()


def streams(seed: int, direction: int) -> list[np.random.Generator]:
    """One direction's six generators: jitter, Bernoulli loss, Gilbert-Elliott (4)."""
    children = np.random.SeedSequence([seed, STREAM_TAG, direction]).spawn(6)
    return [np.random.default_rng(c) for c in children]
