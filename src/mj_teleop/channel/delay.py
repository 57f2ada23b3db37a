"""Delay models: each packet's send tick -> its arrival tick (section 2.2; issue 10).

Not-a-whole-tick rule: a packet sent at tick k with delay d seconds arrives at
the first tick a with a*dt >= k*dt + d, i.e. a = k + ceil(d/dt); a delay within
``TICK_TOL`` (relative) of a whole tick counts as that tick, the same tolerance
the scene uses to accept delays as whole ticks.  Never earlier: no packet from
the future.  Pure numpy.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mj_teleop.channel.streams import NEVER, Stream
from mj_teleop.ticks import TICK_TOL

__all__ = ["DISTRIBUTIONS", "MODELS", "ConstantDelay", "JitterDelay", "TraceDelay",
           "delay_ticks", "jitter_sampler"]

#: Channel models: ``[channel] model``.
MODELS = ("constant", "jitter", "trace")
#: Jitter distributions: ``[channel] distribution``.  jitter = the scale (s), shape for
#: gamma and pareto.  uniform: U(0, jitter); normal: |N(0, jitter²)| (a zero-mean
#: normal truncated at 0, i.e. half-normal); gamma: Gamma(shape, scale=jitter)
#: (with T, a shifted gamma); pareto: Lomax (Pareto II), jitter·((1-U)^(-1/shape) - 1),
#: starting at 0 with a power-law tail of index shape.
DISTRIBUTIONS = ("uniform", "normal", "gamma", "pareto")


def delay_ticks(delay_s: np.ndarray | float, dt: float) -> np.ndarray:
    """ceil(delay/dt) with the scene's whole-tick tolerance: the not-a-whole-tick rule.

    A delay beyond ``NEVER`` ticks (a heavy tail's outlier, inf) is ``NEVER``: it never arrives.

    >>> delay_ticks([0.0, 0.25, 0.2505], 0.001).tolist()  # 0.2505 s is 250.5 ticks: 251
    [0, 250, 251]
    """
    x = np.asarray(delay_s, dtype=float) / dt
    x = np.minimum(np.where(np.isnan(x), np.inf, x), float(NEVER))
    return np.ceil(x - TICK_TOL * np.maximum(1.0, np.abs(x))).astype(np.int64)


# --- delay models: packet send ticks -> arrival ticks ---------------------------


class ConstantDelay:
    """Every packet takes ``T`` ticks (section 2.2)."""

    horizon = None

    def __init__(self, T: int):
        self.T = int(T)

    def arrivals(self, send: np.ndarray) -> np.ndarray:
        """The arrival ticks of packets sent at ticks ``send``: ``send + T``."""
        return send + self.T


def jitter_sampler(distribution: str, jitter: float, shape: float,
                   rng: np.random.Generator) -> Callable[[int], np.ndarray]:
    """``draw(n)``: n jitter values (s) from the named distribution (see ``DISTRIBUTIONS``)."""
    if distribution == "uniform":
        return lambda n: rng.uniform(0.0, jitter, n)
    if distribution == "normal":
        return lambda n: np.abs(rng.normal(0.0, jitter, n))
    if distribution == "gamma":
        return lambda n: rng.gamma(shape, jitter, n)
    if distribution == "pareto":  # jitter = 0: zeros, not 0·inf
        return lambda n: jitter * rng.pareto(shape, n) if jitter > 0 else np.zeros(n)
    raise ValueError(f"unknown jitter distribution {distribution!r} "
                     f"(one of {', '.join(DISTRIBUTIONS)})")


class JitterDelay:
    """delay = T + a random part per packet: arrival = send + T + ceil(jitter/dt)."""

    horizon = None

    def __init__(self, T: int, dt: float, distribution: str, jitter: float, shape: float,
                 rng: np.random.Generator):
        self.T, self.dt = int(T), dt
        self._jitter = Stream(jitter_sampler(distribution, jitter, shape, rng))

    def draw(self, n: int) -> np.ndarray:
        """The random parts (s) of the next n packets (what ``arrivals`` uses)."""
        return self._jitter.take(n)

    def arrivals(self, send: np.ndarray) -> np.ndarray:
        """The arrival ticks of packets sent at ticks ``send``, each with the next jitter
        drawn (``delay_ticks``: ``NEVER`` for an outlier past it)."""
        return send + self.T + delay_ticks(self.draw(len(send)), self.dt)


class TraceDelay:
    """A recorded network: the one-way delay as a function of send time, replayed.

    A packet sent at tick k takes the delay of the trace's latest row sent at or
    before k·dt (times counted from the trace's first row); a row whose delay is
    NaN (empty in the CSV) loses the packets it covers.  The trace is not looped:
    ``horizon`` is the first tick it does not cover, and ``arrivals`` refuses
    packets sent from there on (the scene refuses a trace shorter than the run).
    """

    def __init__(self, send_times: np.ndarray, delays: np.ndarray, dt: float):
        t = np.asarray(send_times, dtype=float)
        self.dt = dt
        self._row_ticks = (t - t[0]) / dt
        d = np.asarray(delays, dtype=float)
        self._lost = np.isnan(d)
        self._ticks = np.where(self._lost, 0, delay_ticks(np.where(self._lost, 0.0, d), dt))
        self.horizon = int(np.floor(self._row_ticks[-1] + TICK_TOL * max(1.0, self._row_ticks[-1])))
        self.horizon += 1

    def rows(self, send: np.ndarray) -> np.ndarray:
        """The trace row each send tick uses."""
        if len(send) and send[-1] >= self.horizon:
            raise ValueError(f"the delay trace covers ticks 0..{self.horizon - 1}; "
                             f"a packet sent at tick {int(send[-1])} is past its end")
        x = send.astype(float)
        return np.searchsorted(self._row_ticks, x + TICK_TOL * np.maximum(1.0, x), side="right") - 1

    def arrivals(self, send: np.ndarray) -> np.ndarray:
        """The arrival ticks of packets sent at (increasing) ticks ``send``, -1 for a packet
        its row loses; ValueError for a send tick past the trace's ``horizon``."""
        i = self.rows(send)
        return np.where(self._lost[i], -1, send + self._ticks[i])


# --- loss models: n packets in send order -> lost mask -------------------------
