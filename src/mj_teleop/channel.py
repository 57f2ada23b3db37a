"""The communication channel: section 2.2's delays, and a network (issue 10).

    x_m^T(t) = x_m(t - T1),  x_s^T(t) = x_s(t - T2)      (and likewise for ẋ, f̂)

``ConstantLink`` delays whatever it carries by a whole number of ticks (the
scene refuses delays that are not whole ticks, STYLE.md §3); before the first
sample has crossed, the receiver sees the sender's initial state.  It also
says what the receiver holds (send tick, age, fresh), and its FIFO is the one
the fast loop uses inline (``fifo``).

``Link`` is one direction of a network: the sender transmits every
``packet_period`` ticks; a delay model (``ConstantDelay``, ``JitterDelay``,
``TraceDelay``) gives each packet its arrival tick; loss models
(``BernoulliLoss``, ``GilbertElliott``) drop packets; the receiver holds the
newest packet that has arrived.  ``make_channel(scene)`` builds both directions
from the scene's ``[channel]`` keys, which ``validate_channel`` checks.

Pure Python and numpy: no MuJoCo; the only I/O is ``load_delay_trace``.
"""

from __future__ import annotations

import difflib
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop._text import MAX_TRACE_BYTES, csv_rows, is_number, read_user_file, row_excerpt
from mj_teleop.errors import SceneError
from mj_teleop.ticks import TICK_TOL

# ---------------------------------------------------------------------------
# A network between master and slave (issue 10): varying delay, loss, a packet
# rate below the control rate, recorded traces.  Still pure: numpy only.
# ---------------------------------------------------------------------------
#
# Each direction is a ``Link``: a sender that transmits at every ``packet_period``
# ticks, a delay model that gives each packet its arrival tick, zero or more loss
# models, and a receiver that at each tick holds the newest packet that has
# arrived (the largest send tick among arrivals so far).  A packet that arrives
# after a newer one is dropped as stale; when nothing new arrives the receiver
# holds what it has; before the first arrival it holds ``initial`` (the sender's
# state before the run, send tick -1).
#
# Not-a-whole-tick rule: a packet sent at tick k with delay d seconds arrives at
# the first tick a with a*dt >= k*dt + d, i.e. a = k + ceil(d/dt); a delay within
# 1e-9 (relative) of a whole tick counts as that tick, the same tolerance the
# scene uses to accept delays as whole ticks.  Never earlier: no packet from the
# future.
#
# Random numbers are drawn in fixed-size batches from generators seeded by
# ``SeedSequence([seed, _STREAM_TAG, direction])`` (direction 1: master→slave,
# T1; 2: slave→master, T2), one child stream per purpose, so the outputs do not
# depend on how many ticks are computed at once.

#: Channel models: ``[channel] model``.
MODELS = ("constant", "jitter", "trace")
#: Jitter distributions: ``[channel] distribution``.  jitter = the scale (s), shape for
#: gamma and pareto.  uniform: U(0, jitter); normal: |N(0, jitter²)| (a zero-mean
#: normal truncated at 0, i.e. half-normal); gamma: Gamma(shape, scale=jitter)
#: (with T, a shifted gamma); pareto: Lomax (Pareto II), jitter·((1-U)^(-1/shape) - 1),
#: starting at 0 with a power-law tail of index shape.
DISTRIBUTIONS = ("uniform", "normal", "gamma", "pareto")
#: The direction ids (they mirror T1, T2).
TO_SLAVE, TO_MASTER = 1, 2
#: The longest delay (s) a scene may give a direction (T1, T2, a jitter's scale) and the
#: analysis may take (``analysis.delays``): beyond it no arm or network means anything.
MAX_DELAY = 1e4
#: Bytes one packet in flight takes in the constant channel's FIFO (a tuple of a few
#: floats and its slot; measured about 150 for smc's three fields): the channel's memory.
PACKET_BYTES = 200

_STREAM_TAG = 10  # issue 10: keeps these streams apart from other users of sim.seed
_BATCH = 4096  # random numbers drawn per refill (fixed: outputs do not depend on it)
_BLOCK = 4096  # receiver ticks computed at once
_NEVER = np.iinfo(np.int64).max // 4  # a run length that never ends (p = 0 or r = 0)


def delay_ticks(delay_s: np.ndarray | float, dt: float) -> np.ndarray:
    """ceil(delay/dt) with the scene's whole-tick tolerance: the not-a-whole-tick rule.

    A delay beyond ``_NEVER`` ticks (a heavy tail's outlier, inf) is ``_NEVER``: it never arrives.
    """
    x = np.asarray(delay_s, dtype=float) / dt
    x = np.minimum(np.where(np.isnan(x), np.inf, x), float(_NEVER))
    return np.ceil(x - TICK_TOL * np.maximum(1.0, np.abs(x))).astype(np.int64)


class _Stream:
    """Values from ``draw(n)``, drawn in fixed batches, handed out in any sizes."""

    __slots__ = ("_draw", "_buf", "_pos")

    def __init__(self, draw: Callable[[int], np.ndarray]):
        self._draw = draw
        self._buf = np.empty(0)
        self._pos = 0

    def take(self, n: int) -> np.ndarray:
        parts, need = [], n
        while need > 0:
            if self._pos == len(self._buf):
                self._buf, self._pos = self._draw(_BATCH), 0
            m = min(need, len(self._buf) - self._pos)
            parts.append(self._buf[self._pos:self._pos + m])
            self._pos += m
            need -= m
        return np.concatenate(parts) if len(parts) != 1 else parts[0].copy()


# --- delay models: packet send ticks -> arrival ticks ---------------------------


class ConstantDelay:
    """Every packet takes ``T`` ticks (section 2.2)."""

    horizon = None

    def __init__(self, T: int):
        self.T = int(T)

    def arrivals(self, send: np.ndarray) -> np.ndarray:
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
        self._jitter = _Stream(jitter_sampler(distribution, jitter, shape, rng))

    def draw(self, n: int) -> np.ndarray:
        """The random parts (s) of the next n packets (what ``arrivals`` uses)."""
        return self._jitter.take(n)

    def arrivals(self, send: np.ndarray) -> np.ndarray:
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
        i = self.rows(send)
        return np.where(self._lost[i], -1, send + self._ticks[i])


# --- loss models: n packets in send order -> lost mask -------------------------


class BernoulliLoss:
    """Each packet is lost independently with probability ``p``."""

    def __init__(self, p: float, rng: np.random.Generator):
        self.p = p
        self._u = _Stream(rng.random)

    def lost(self, n: int) -> np.ndarray:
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
        self._good_len = _Stream(self._lengths(g_len, p))
        self._bad_len = _Stream(self._lengths(b_len, r))
        self._u = _Stream(u.random)
        pi_bad = p / (p + r) if p + r > 0 else 0.0
        self._bad = bool(init.random() < pi_bad)
        self._rem = int((self._bad_len if self._bad else self._good_len).take(1)[0])
        self._runs: list[tuple[bool, int]] = []

    @staticmethod
    def _lengths(rng: np.random.Generator, q: float) -> Callable[[int], np.ndarray]:
        if q == 0.0:
            return lambda n: np.full(n, _NEVER, dtype=np.int64)
        return lambda n: rng.geometric(q, n)

    def states(self, n: int) -> np.ndarray:
        """Whether each of the next n packets is sent in the bad state."""
        out = np.empty(n, dtype=bool)
        pos = 0
        while pos < n:
            if self._rem == 0:
                self._bad = not self._bad
                if not self._runs:  # the next 2·_BATCH runs at once: good, bad alternate
                    g = self._good_len.take(_BATCH)
                    b = self._bad_len.take(_BATCH)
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
        h = np.where(self.states(n), self.h_bad, self.h_good)
        return self._u.take(n) < h


# --- one direction: sender, network, receiver ----------------------------------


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
        sample and pops what arrives itself (``simulate.run``'s fast path).  The link's
        own tick count is then not advanced: ``record(n)`` takes the ticks run."""
        return self._buf.append, self._buf.popleft

    @property
    def send_tick(self) -> int:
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
                 initial: Any = None, block: int = _BLOCK):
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

_DIR_NAME = {TO_SLAVE: "master→slave", TO_MASTER: "slave→master"}
#: Each direction's short name, as in the trajectory's columns (delay_m2s, ...).
DIRECTIONS = {TO_SLAVE: "m2s", TO_MASTER: "s2m"}
_PROBABILITIES = ("loss", "ge_p", "ge_r", "ge_loss_good", "ge_loss_bad")


def coerce_pair(raw: Any, default: Any, src: str, where: str) -> Any:
    """A [channel] key's value: one of the default's type, or a pair of them."""
    kind = type(default)
    names = {float: "a number", int: "a whole number", str: "a string"}

    def one(v: Any) -> Any:
        if kind is float and isinstance(v, (int, float)) and not isinstance(v, bool):
            if not math.isfinite(v):
                raise SceneError(f"{src}: {where} = {raw!r}: expected a finite number")
            return float(v)
        if kind is int and isinstance(v, int) and not isinstance(v, bool):
            return v
        if kind is str and isinstance(v, str):
            return v
        raise SceneError(f"{src}: {where} = {raw!r}: expected {names[kind]}, or a pair "
                         f"[master→slave, slave→master] of them")

    if isinstance(raw, (list, tuple)):
        if len(raw) != 2:
            raise SceneError(f"{src}: {where} = {raw!r}: a list must be a pair "
                             "[master→slave, slave→master]")
        return (one(raw[0]), one(raw[1]))
    return one(raw)


def link_value(cfg: Any, key: str, direction: int) -> Any:
    """The value of [channel] ``key`` for one direction (TO_SLAVE or TO_MASTER)."""
    v = getattr(cfg, key)
    return v[direction - 1] if isinstance(v, tuple) else v


def trace_path(value: str, scene_path: Path | None) -> Path:
    """A trace file: a bare name (no folder, no suffix) is a shipped trace,
    ``scenes/traces/<name>.csv``; anything else is relative to the scene file."""
    p = Path(value)
    if is_shipped_trace(value):
        from mj_teleop._resources import scenes_dir

        return scenes_dir() / "traces" / f"{value}.csv"
    if not p.is_absolute() and scene_path is not None:
        p = scene_path.parent / p
    return p


def is_shipped_trace(value: str) -> bool:
    return bool(value) and "/" not in value and "\\" not in value and not Path(value).suffix


def load_delay_trace(path: Path, where: str = "channel.trace", sha256: str = ""
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Read a delay trace: CSV rows of (send time s, one-way delay s); a header is allowed.

    An empty or ``nan`` delay is a lost packet (NaN in the result).  Send times
    must be finite and strictly increasing, delays finite and >= 0.  ``sha256``,
    if given, must be the file's (a run folder's scene.toml records it).

    Raises:
      SceneError: naming ``where``, the file, the row and a short excerpt of it.
    """
    import hashlib

    loc = f"{where} = {str(path)!r}"
    raw = read_user_file(path, loc, MAX_TRACE_BYTES, "the trace")
    if sha256:
        got = hashlib.sha256(raw).hexdigest()
        if got != sha256:
            raise SceneError(f"{loc}: the trace changed since the scene was written (its "
                             f"SHA-256 is {got[:12]}..., channel.trace_sha256 is "
                             f"{sha256[:20]!r}); restore it or clear channel.trace_sha256")
    ts: list[float] = []
    ds: list[float] = []
    for i, row in csv_rows(path, loc, raw):
        if len(row) != 2:
            raise SceneError(f"{loc}: row {i}: expected two columns send_time, delay (s); "
                             f"got {row_excerpt(row)}")
        t_txt, d_txt = row[0].strip(), row[1].strip()
        try:
            t = float(t_txt)
            d = float("nan") if d_txt == "" else float(d_txt)
        except ValueError:
            if not ts and i == 1 and not is_number(t_txt) and not is_number(d_txt):
                continue  # a header such as "send_time,delay"
            raise SceneError(f"{loc}: row {i}: not numbers (send time s, delay s or empty "
                             f"for lost): {row_excerpt(row)}") from None
        if not math.isfinite(t):
            raise SceneError(f"{loc}: row {i}: the send time must be finite: {row_excerpt(row)}")
        if math.isinf(d) or d < 0:
            raise SceneError(f"{loc}: row {i}: a delay must be >= 0 s, or empty or nan for a "
                             f"lost packet: {row_excerpt(row)}")
        if ts and t <= ts[-1]:
            raise SceneError(f"{loc}: row {i}: send times must increase strictly "
                             f"({t!r} after {ts[-1]!r})")
        ts.append(t)
        ds.append(d)
    if not ts:
        raise SceneError(f"{loc}: the delay trace has no rows of send time, delay")
    return np.asarray(ts), np.asarray(ds)


def validate_channel(scene: Any, src: str) -> None:
    """Check every [channel] key but T1, T2 (which ``scene._validate`` checks).

    Raises:
      SceneError: naming the file, the field, the value and what is accepted.
    """
    ch, sim = scene.channel, scene.sim
    for d in (TO_SLAVE, TO_MASTER):
        def bad(key: str, accepted: str, d: int = d) -> SceneError:
            v = getattr(ch, key)
            side = f"the {_DIR_NAME[d]} value: " if isinstance(v, tuple) else ""
            return SceneError(f"{src}: channel.{key} = {_show(v)}: {side}{accepted}")

        def get(key: str, d: int = d) -> Any:
            return link_value(ch, key, d)

        model = get("model")
        if model not in MODELS:
            raise bad("model", f"must be one of {', '.join(MODELS)}{_hint(model, MODELS)}")
        dist = get("distribution")
        if dist not in DISTRIBUTIONS:
            raise bad("distribution",
                      f"must be one of {', '.join(DISTRIBUTIONS)}{_hint(dist, DISTRIBUTIONS)}")
        if not 0 <= get("jitter") <= MAX_DELAY:
            raise bad("jitter", "must be >= 0 and at most "
                      f"{MAX_DELAY:g} s (the scale of the jitter distribution)")
        if get("shape") <= 0:
            raise bad("shape", "must be > 0 (the gamma or pareto shape)")
        for key in _PROBABILITIES:
            if not 0.0 <= get(key) <= 1.0:
                raise bad(key, "a probability must be in [0, 1]")
        if get("packet_period") < 1:
            raise bad("packet_period", "must be >= 1 (control ticks between packets)")
        if model == "trace":
            if not get("trace"):
                raise bad("trace", 'model = "trace" needs trace = a CSV of send time, delay '
                          "(a path relative to the scene file, or a shipped trace's name)")
            path = trace_path(get("trace"), scene.path)
            t, _ = load_delay_trace(path, f"{src}: channel.trace", get("trace_sha256"))
            span, need = float(t[-1] - t[0]), (sim.n_steps - 1) * sim.tick
            if span < need - TICK_TOL * max(1.0, need):
                raise SceneError(
                    f"{src}: channel.trace = {str(path)!r}: the trace covers {span:g} s of send "
                    f"times, the run sends until {need:g} s (sim.duration = {sim.duration:g}); "
                    "a trace is not looped: give a longer trace or a shorter run")


def _show(v: Any) -> str:
    return repr(list(v)) if isinstance(v, tuple) else repr(v)


def _hint(value: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(value), choices, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _streams(seed: int, direction: int) -> list[np.random.Generator]:
    children = np.random.SeedSequence([seed, _STREAM_TAG, direction]).spawn(6)
    return [np.random.default_rng(c) for c in children]


@dataclass(frozen=True)
class LinkParams:
    """One direction of the channel, as numbers (``mj_teleop.blocks.link_params`` makes
    them from a scene's ``[channel]``).

    ``T``: the constant part of the delay (control ticks); ``dt``: the control tick (s);
    ``model``, ``distribution``, ``jitter``, ``shape``, ``loss``, ``ge_*``,
    ``packet_period``: as the ``[channel]`` keys (module docstring); ``trace``: the
    delay trace's (send times, delays) arrays for ``model = "trace"``; ``seed`` and
    ``direction`` (``TO_SLAVE``, ``TO_MASTER``) pick its random streams.
    """

    T: int
    dt: float
    model: str = "constant"
    distribution: str = "uniform"
    jitter: float = 0.0
    shape: float = 2.0
    loss: float = 0.0
    ge_p: float = 0.0
    ge_r: float = 1.0
    ge_loss_good: float = 0.0
    ge_loss_bad: float = 1.0
    packet_period: int = 1
    trace: tuple[np.ndarray, np.ndarray] | None = field(default=None, compare=False,
                                                        repr=False)
    seed: int = 0
    direction: int = TO_SLAVE

    @property
    def gilbert_elliott(self) -> bool:
        """Whether the Gilbert-Elliott loss model is on."""
        return self.ge_p > 0 or self.ge_loss_good > 0

    @property
    def constant(self) -> bool:
        """The paper's channel: a constant delay, no loss, a packet every tick."""
        return (self.model == "constant" and self.packet_period == 1 and self.loss == 0
                and not self.gilbert_elliott)


def make_link(p: LinkParams, initial: Any = None, block: int = _BLOCK) -> ConstantLink | Link:
    """One direction of the channel.

    The constant model without loss and with a packet every tick is a
    ``ConstantLink``; anything else a ``Link``.
    """
    if p.constant:
        return ConstantLink(p.T, initial)
    rngs = _streams(p.seed, p.direction)
    if p.model == "constant":
        delay: Any = ConstantDelay(p.T)
    elif p.model == "jitter":
        delay = JitterDelay(p.T, p.dt, p.distribution, p.jitter, p.shape, rngs[0])
    elif p.model == "trace":
        if p.trace is None:
            raise ValueError("a trace link needs its trace's (send times, delays) arrays")
        delay = TraceDelay(p.trace[0], p.trace[1], p.dt)
    else:
        raise ValueError(f"unknown channel model {p.model!r} (one of {', '.join(MODELS)})")
    losses: list[Any] = []
    if p.loss > 0:
        losses.append(BernoulliLoss(p.loss, rngs[1]))
    if p.gilbert_elliott:
        losses.append(GilbertElliott(p.ge_p, p.ge_r, p.ge_loss_good, p.ge_loss_bad, rngs[2:6]))
    return Link(delay, losses, p.packet_period, initial, block)


def make_channel(links: tuple[LinkParams, LinkParams], master0: Any = None,
                 slave0: Any = None, block: int = _BLOCK
                 ) -> tuple[ConstantLink | Link, ConstantLink | Link]:
    """Both directions: ``links`` = (master→slave, slave→master) params.

    ``master0``/``slave0`` are what each receiver holds before the first packet
    arrives (the sender's state before the run).
    """
    return make_link(links[0], master0, block), make_link(links[1], slave0, block)
