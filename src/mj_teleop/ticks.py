"""Time as an integer count of control ticks (STYLE.md §3): the one tolerance for "whole".

A duration, delay or period is converted to ticks once, when a scene is
loaded, and refused if it is not a whole number of them: never rounded.  A
value within ``TICK_TOL`` (relative) of a whole number of ticks counts as that
number, whether the scene checks a delay, the channel rounds a packet's
delay up to its arrival tick, or a trace's span is compared with a run.

Pure standard library.
"""

from __future__ import annotations

import math

__all__ = ["MAX_TICKS", "TICK_TOL", "is_whole", "to_ticks"]

#: Relative tolerance of "a whole number of ticks".
TICK_TOL = 1e-9
#: The most ticks a run may count: up to 2^53 a float64 holds every whole number exactly.
MAX_TICKS = 2**53


def is_whole(value: float, tick: float) -> bool:
    """Whether ``value`` is a whole number of ``tick`` (within ``TICK_TOL``); never for a
    quotient that overflows (1e308 s of 1 ms ticks)."""
    n = value / tick
    if not math.isfinite(n):
        return False
    return abs(n - round(n)) <= TICK_TOL * max(1.0, abs(n))


def to_ticks(value: float, tick: float) -> int:
    """``value / tick`` as a whole number (for a value ``is_whole`` accepts)."""
    return int(round(value / tick))
