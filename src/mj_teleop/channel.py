"""The delayed communication channel of section 2.2.

    x_m^T(t) = x_m(t - T1),  x_s^T(t) = x_s(t - T2)      (and likewise for ẋ, f̂)

A ``DelayLine`` delays whatever it carries by a whole number of ticks (the
scene refuses delays that are not whole ticks, STYLE.md §3).  Before the first
sample has crossed, the receiver sees the sender's initial state.  Pure
Python: no MuJoCo, no I/O.
"""

from __future__ import annotations

from typing import Generic, TypeVar

S = TypeVar("S")


class DelayLine(Generic[S]):
    """A FIFO of ``delay`` ticks: ``transmit(s_k)`` returns ``s_{k - delay}``.

    Args:
      delay: the delay in ticks, >= 0 (0: the receiver sees the sample at once).
      initial: what the receiver sees before the first sample arrives.
    """

    __slots__ = ("delay", "_buf", "_i")

    def __init__(self, delay: int, initial: S):
        if not isinstance(delay, int) or isinstance(delay, bool) or delay < 0:
            raise ValueError(f"delay must be a whole number of ticks >= 0, got {delay!r}")
        self.delay = delay
        self._buf: list[S] = [initial] * delay
        self._i = 0

    def transmit(self, sample: S) -> S:
        """Send ``sample`` at this tick; return what arrives at this tick."""
        if self.delay == 0:
            return sample
        i = self._i
        out = self._buf[i]
        self._buf[i] = sample
        self._i = i + 1 if i + 1 < self.delay else 0
        return out


class Channel:
    """The two directions of the teleoperation channel (Fig. 1).

    master→slave carries (x_m, ẋ_m, f̂_h) delayed by T1 ticks;
    slave→master carries (x_s, ẋ_s, f̂_e) delayed by T2 ticks.
    """

    __slots__ = ("to_slave", "to_master")

    def __init__(self, T1_ticks: int, T2_ticks: int,
                 master0: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 slave0: tuple[float, float, float] = (0.0, 0.0, 0.0)):
        self.to_slave: DelayLine[tuple[float, float, float]] = DelayLine(T1_ticks, master0)
        self.to_master: DelayLine[tuple[float, float, float]] = DelayLine(T2_ticks, slave0)
