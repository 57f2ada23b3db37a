"""Loss models: n packets in send order -> which are lost (Bernoulli, Gilbert-Elliott).

Pure numpy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from mj_teleop.channel.streams import BATCH, NEVER, Stream

__all__ = ["BernoulliLoss", "GilbertElliott"]


class BernoulliLoss:
    """Each packet is lost independently with probability ``p``."""

    def __init__(self, p: float, rng: np.random.Generator):
        self.p = p
        self._u = Stream(rng.random)

    def lost(self, n: int) -> np.ndarray:
        """Whether each of the next n packets is lost (a bool array), each with probability p."""
        return self._u.take(n) < self.p


class GilbertElliott:
    """Gilbert-Elliott loss: a two-state Markov chain over packets.

    P(good→bad) = p, P(bad→good) = r; a packet is lost with probability h_good in
    the good state, h_bad in the bad one.  The chain starts in its stationary
    distribution, π_bad = p/(p + r) (good when p = r = 0), so the loss rate is
    (r·h_good + p·h_bad)/(p + r) from the first packet; with h_good = 0, h_bad = 1
    it is p/(p + r), and loss bursts are the bad runs, geometric with mean 1/r.
    The runs are drawn as geometric lengths: a good run ~ Geom(p), a bad ~ Geom(r).
    """

    def __init__(self, p: float, r: float, h_good: float, h_bad: float,
                 rngs: Sequence[np.random.Generator]):
        g_len, b_len, u, init = rngs
        self.p, self.r, self.h_good, self.h_bad = p, r, h_good, h_bad
        self._good_len = Stream(self._lengths(g_len, p))
        self._bad_len = Stream(self._lengths(b_len, r))
        self._u = Stream(u.random)
        pi_bad = p / (p + r) if p + r > 0 else 0.0
        self._bad = bool(init.random() < pi_bad)
        self._rem = int((self._bad_len if self._bad else self._good_len).take(1)[0])
        self._runs: list[tuple[bool, int]] = []

    @staticmethod
    def _lengths(rng: np.random.Generator, q: float) -> Callable[[int], np.ndarray]:
        if q == 0.0:
            return lambda n: np.full(n, NEVER, dtype=np.int64)
        return lambda n: rng.geometric(q, n)

    def states(self, n: int) -> np.ndarray:
        """Whether each of the next n packets is sent in the bad state."""
        out = np.empty(n, dtype=bool)
        pos = 0
        while pos < n:
            if self._rem == 0:
                self._bad = not self._bad
                if not self._runs:  # the next 2·BATCH runs at once: good, bad alternate
                    g = self._good_len.take(BATCH)
                    b = self._bad_len.take(BATCH)
                    pairs = (b, g) if self._bad else (g, b)
                    lengths = np.column_stack(pairs).ravel().tolist()
                    self._runs = lengths[::-1]  # pop() from the end
                self._rem = self._runs.pop()
            m = min(self._rem, n - pos)
            out[pos:pos + m] = self._bad
            pos += m
            self._rem -= m
        return out

    def lost(self, n: int) -> np.ndarray:
        """Whether each of the next n packets is lost (a bool array): with probability h_bad
        when sent in the bad state (``states``), h_good in the good one."""
        h = np.where(self.states(n), self.h_bad, self.h_good)
        return self._u.take(n) < h


# --- one direction: sender, network, receiver ----------------------------------
