"""One direction's receiver: the constant link, the network's link, and what they record.

``ConstantLink`` delays whatever it carries by a whole number of ticks (the
scene refuses delays that are not whole ticks, STYLE.md §3); before the first
sample has crossed, the receiver sees the sender's initial state.  It also
says what the receiver holds (send tick, age, fresh), and its FIFO is the one
the fast loop uses inline (``fifo``).

``Link`` is one direction of a network: the sender transmits every
``packet_period`` ticks; a delay model (``channel.delay``) gives each packet its
arrival tick; loss models (``channel.loss``) drop packets; the receiver holds
the newest packet that has arrived (the largest send tick among arrivals so
far).  A packet that arrives after a newer one is dropped as stale; when
nothing new arrives the receiver holds what it has; before the first arrival it
holds ``initial`` (the sender's state before the run, send tick -1).
Pure Python and numpy.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from mj_teleop.channel.delay import ConstantDelay, JitterDelay, TraceDelay
    from mj_teleop.channel.loss import BernoulliLoss, GilbertElliott

__all__ = ["BLOCK", "LATE", "LOST", "STALE", "USED", "ConstantLink", "Link", "LinkRecord",
           "loss_bursts", "packet_fates"]

#: Receiver ticks computed at once.
BLOCK = 4096


@dataclass(frozen=True)
class LinkRecord:
    """What one direction did over the ticks run so far (for metrics and plots).

    Per tick k: ``send_tick`` of what the receiver held (-1: the initial state),
    ``age`` = k - send_tick, ``fresh``: the tick got a newer packet.  Per packet
    (in send order): ``packet_send`` tick and ``packet_arrival`` tick (-1: lost),
    ``packet_used``: held at some tick (False for lost, stale, not yet arrived).
    """

    send_tick: np.ndarray
    age: np.ndarray
    fresh: np.ndarray
    packet_send: np.ndarray
    packet_arrival: np.ndarray
    packet_used: np.ndarray

    @property
    def lost(self) -> np.ndarray:
        """Per packet: it never arrives (``packet_arrival`` = -1)."""
        return self.packet_arrival < 0

    @property
    def stale(self) -> np.ndarray:
        """Packets that arrived within the run but were not newer than what was held."""
        n = len(self.send_tick)
        return (self.packet_arrival >= 0) & (self.packet_arrival < n) & ~self.packet_used


def loss_bursts(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive True in ``lost`` (packets lost in a row)."""
    x = np.concatenate(([0], np.asarray(lost, dtype=np.int8), [0]))
    edges = np.flatnonzero(np.diff(x))
    return edges[1::2] - edges[::2]


#: ``packet_fates`` codes, in order (``trajectory.PACKET_FATES`` repeats them for the files).
USED, LOST, STALE, LATE = 0, 1, 2, 3


def packet_fates(rec: LinkRecord) -> np.ndarray:
    """Each packet's fate (int8): USED (held at some tick), LOST, STALE (arrived within the
    record's ticks, never the newest held: overtaken), LATE (not arrived by its last tick)."""
    fate = np.full(len(rec.packet_send), LATE, dtype=np.int8)
    fate[rec.packet_used] = USED
    fate[rec.lost] = LOST
    fate[rec.stale] = STALE
    return fate


def _record(n: int, send_tick: np.ndarray, psend: np.ndarray, parr: np.ndarray) -> LinkRecord:
    prev = np.concatenate(([-1], send_tick[:-1]))
    ok = (parr >= 0) & (parr < n)
    used = np.zeros(len(psend), dtype=bool)
    used[ok] = send_tick[parr[ok]] == psend[ok]
    return LinkRecord(send_tick=send_tick, age=np.arange(n) - send_tick,
                      fresh=send_tick != prev, packet_send=psend, packet_arrival=parr,
                      packet_used=used)


class ConstantLink:
    """The constant channel, section 2.2: ``transmit(s_k)`` returns ``s_{k - T}``
    (``initial`` for k < T), with the receiver's bookkeeping (send tick, age, fresh)."""

    __slots__ = ("T", "_buf", "_k")

    def __init__(self, T: int, initial: Any):
        if not isinstance(T, int) or isinstance(T, bool) or T < 0:
            raise ValueError(f"delay must be a whole number of ticks >= 0, got {T!r}")
        self.T = T
        self._buf = deque([initial] * T)
        self._k = 0

    def transmit(self, sample: Any) -> Any:
        """Send ``sample`` at this tick; return what the receiver holds at this tick."""
        self._k += 1
        buf = self._buf
        buf.append(sample)
        return buf.popleft()

    def fifo(self) -> tuple[Callable[[Any], None], Callable[[], Any]]:
        """``(push, pop)``, the FIFO ``transmit`` uses, for a loop that pushes the tick's
        sample and pops what arrives itself.  The link's
        own tick count is then not advanced: ``record(n)`` takes the ticks run."""
        return self._buf.append, self._buf.popleft

    @property
    def send_tick(self) -> int:
        """The tick what the receiver holds at the latest ``transmit`` was sent (-1: the
        initial value)."""
        now = self._k - 1
        return now - self.T if now >= self.T else -1

    @property
    def age(self) -> int:
        """Ticks since what the receiver holds was sent (now - send tick)."""
        return self._k - 1 - self.send_tick

    @property
    def fresh(self) -> bool:
        """Whether this tick's value arrived at this tick."""
        return self._k - 1 >= self.T

    def record(self, n: int | None = None) -> LinkRecord:
        """Per tick and per packet, over the first ``n`` ticks (default: those transmitted).

        The constant channel's record is known in closed form, so ``n`` may
        exceed the ticks transmitted (``simulate.run`` runs this channel inline).
        """
        n = self._k if n is None else int(n)
        k = np.arange(n)
        st = np.where(k >= self.T, k - self.T, -1)
        return _record(n, st, k, k + self.T)


class Link:
    """One direction of a network: sender every ``period`` ticks, delay, loss, receiver.

    ``transmit(sample)`` is called once per control tick k = 0, 1, ... with the
    sender's current packet; it returns the newest packet that has arrived by
    tick k (the largest send tick among the arrivals), or ``initial`` before the
    first.  After the call ``send_tick``, ``age`` and ``fresh`` describe it.
    Arrival ticks are computed ``block`` ticks at a time (vectorized), so the
    per-tick cost is a list append and two indexings.
    """

    __slots__ = ("delay", "losses", "period", "horizon", "_block", "_t0", "_held", "_it",
                 "_sent", "_off", "_pend_s", "_pend_a", "_last", "_hist", "_psend", "_parr")

    def __init__(self, delay: ConstantDelay | JitterDelay | TraceDelay,
                 losses: Sequence[BernoulliLoss | GilbertElliott] = (), period: int = 1,
                 initial: Any = None, block: int = BLOCK):
        if not isinstance(period, int) or isinstance(period, bool) or period < 1:
            raise ValueError(f"packet period must be a whole number of ticks >= 1, got {period!r}")
        self.delay, self.losses, self.period = delay, tuple(losses), period
        self.horizon = delay.horizon
        self._block = int(block)
        self._t0 = 0
        self._held: list[int] = []
        self._it = iter(())  # indices into _sent of what is held, tick by tick, this block
        self._sent: list[Any] = [initial]  # _sent[i] was sent at tick _off + i; -1: initial
        self._off = -1
        self._pend_s = np.empty(0, dtype=np.int64)
        self._pend_a = np.empty(0, dtype=np.int64)
        self._last = -1
        self._hist: list[np.ndarray] = []
        self._psend: list[np.ndarray] = []
        self._parr: list[np.ndarray] = []

    def transmit(self, sample: Any) -> Any:
        """Send ``sample`` at this tick (if it is a send tick); return what is held now."""
        sent = self._sent
        sent.append(sample)
        try:
            return sent[next(self._it)]
        except StopIteration:
            self._advance(self._off + len(sent) - 1)
            return sent[next(self._it)]

    @property
    def now(self) -> int:
        """The tick of the last ``transmit`` (-1 before the first)."""
        return self._off + len(self._sent) - 1 if self._hist else -1

    @property
    def send_tick(self) -> int:
        """The send tick of what the receiver holds (-1: the initial state)."""
        k = self.now
        return self._held[k - self._t0] if k >= 0 else -1

    @property
    def age(self) -> int:
        """Ticks since what the receiver holds was sent (now - send tick)."""
        return self.now - self.send_tick

    @property
    def fresh(self) -> bool:
        """Whether this tick got a newer packet than the tick before."""
        k = self.now
        if k < 0:
            return False
        i = k - self._t0
        prev = self._held[i - 1] if i > 0 else (int(self._hist[-2][-1]) if len(self._hist) > 1
                                                 else -1)
        return self._held[i] != prev

    def _advance(self, t0: int) -> None:
        """Compute what the receiver holds over ticks [t0, t0 + block)."""
        t1 = t0 + self._block
        if self.horizon is not None:
            if t0 >= self.horizon:
                raise ValueError(f"the channel's delay trace ends at tick {self.horizon - 1}; "
                                 f"tick {t0} is past it (a trace must cover the run)")
            t1 = min(t1, self.horizon)
        N = self.period
        send = np.arange(-(-t0 // N) * N, t1, N, dtype=np.int64)
        arr = self.delay.arrivals(send)
        for loss in self.losses:
            arr = np.where(loss.lost(len(send)), -1, arr)
        self._psend.append(send)
        self._parr.append(arr)
        got = arr >= 0
        s_all = np.concatenate((self._pend_s, send[got]))
        a_all = np.concatenate((self._pend_a, arr[got]))
        now = a_all < t1
        self._pend_s, self._pend_a = s_all[~now], a_all[~now]
        best = np.full(t1 - t0, -1, dtype=np.int64)
        np.maximum.at(best, a_all[now] - t0, s_all[now])
        best[0] = max(best[0], self._last)
        held = np.maximum.accumulate(best)
        self._hist.append(held)
        self._last = int(held[-1])
        h0 = int(held[0])
        if h0 > self._off:  # what is held never goes back: forget older samples
            del self._sent[:h0 - self._off]
            self._off = h0
        self._held = held.tolist()
        self._it = iter((held - self._off).tolist())
        self._t0 = t0

    def record(self, n: int | None = None) -> LinkRecord:
        """Per tick and per packet, over the first ``n`` ticks (default and at most: those
        transmitted); a packet counts if sent before tick ``n``."""
        if n is None or n > self.now + 1:
            n = self.now + 1
        st = np.concatenate(self._hist)[:n] if self._hist else np.empty(0, dtype=np.int64)
        psend = np.concatenate(self._psend) if self._psend else np.empty(0, dtype=np.int64)
        parr = np.concatenate(self._parr) if self._parr else np.empty(0, dtype=np.int64)
        keep = psend < n
        return _record(n, st, psend[keep], parr[keep])


# --- the scene's [channel] keys ----------------------------------------------------
#
# Every [channel] key but T1, T2 sets both directions, or, given as a pair
# [master→slave, slave→master] (the order of T1, T2), each one.  The defaults
# live in ``scene.ChannelConfig``.
