"""What the network did to one direction of a bridged run, under the modelled channel's names.

From per-packet records (``Peer.poll()``'s arrivals: seq, the peer's send time, the
local arrival time, the round trip's four times) and per-tick records (when the
loop used which packet, how long the tick took):

**Clock offset** (``packet``, "Clock offset").  Each arrival that echoes one of this
side's packets is a round trip t1 (this side sends), t2 (the peer receives), t3
(the peer sends), t4 (this side receives), giving

    offset = ((t1 - t2) + (t4 - t3)) / 2     this side's clock minus the peer's
    delay  = (t4 - t1) - (t3 - t2)           the round trip, the peer's hold taken off

exact when the two paths take equal time, wrong by at most delay/2 otherwise.  The
estimate is the offset of the least-delay round trip among the last ``window`` ones
(default 64): queueing only lengthens a path, and the least-delay trip has the least
room for an asymmetric part (Mills' clock filter, RFC 5905 section 10, keeps the
least-delay of its last 8 samples; a longer window rides out more queueing, a
shorter one follows the clocks' drift, some 10⁻⁵ s/s between two machines).  Over a
run the estimate is a track, one value per round trip from the trips before it
(``offset_track``); a time before the first round trip takes the first estimate.
A packet is stamped when ``Peer.poll`` reads it, not when the kernel received it: a
side polling once a tick adds up to a tick to the path it measures, so to the
asymmetry (the bound holds; the example peer at 500 Hz on loopback was 0.66 ms off,
bound 0.94 ms).  Two processes on one Linux machine share CLOCK_MONOTONIC
(``time.monotonic``), so there ``offset = 0`` may be given instead.

**Per packet.**  One-way delay = (receive time - offset) - send time, on the peer's
clock; loss from the sequence numbers (those between the first and the last
received that never arrived); reordering (an arrival with a smaller seq than one
before it) and duplicates.

**Per tick.**  The age at use: the tick's time less the held packet's send time on
this side's clock, which is what the modelled channel records as ``delay_<d>``;
and whether the tick got a newer packet (``fresh_<d>``).

``Telemetry.summary`` names what means the same as ``metrics.channel_metrics``
alike (``received_fraction_<d>``, ``loss_burst_mean_<d>``, ``loss_burst_max_<d>``,
``stale_drops_<d>``, ``delay_mean_<d>``, ``delay_p50_<d>``, ``delay_p99_<d>``,
``delay_max_<d>``; <d> the direction received, m2s on the slave side), and adds the
bridge's own (below).  ``deadline`` summarises the loop's tick durations against its
tick.  Percentiles are numpy's ``inverted_cdf``, as the metrics': the p-th is the
smallest value with at least p % of the values at or below it.

Pure Python and numpy.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["MAX_CLOCK_OFFSET", "check_offset", "clock_offset", "deadline", "DIRECTIONS",
           "OffsetEstimate", "offset_track", "one_way_delay", "round_trips", "sequence_stats",
           "Telemetry"]

#: The directions, as the modelled channel's metrics name them (master→slave, slave→master).
DIRECTIONS = ("m2s", "s2m")
#: The largest clock offset (s) a side may be given: two clocks counting from their
#: machines' boots (a monotonic clock) or from 1970 (Unix time, 1.8e9 s now) differ by
#: less, and at 1e10 s a float64 still resolves 2 µs, well under a control tick.
MAX_CLOCK_OFFSET = 1e10
#: Round trips the offset estimate chooses among.
WINDOW = 64
#: Window entries ``offset_track`` copies at once (8 MB).
_CHUNK = 2**20


def _percentile(a: np.ndarray, p: float) -> float:
    return float(np.percentile(a, p, method="inverted_cdf"))


def _stats(prefix: str, a: np.ndarray, suffix: str = "") -> dict[str, float | None]:
    """``<prefix>_mean``, ``_p50``, ``_p99``, ``_max`` of ``a`` (None when empty)."""
    have = len(a) > 0
    return {f"{prefix}_mean{suffix}": float(np.mean(a)) if have else None,
            f"{prefix}_p50{suffix}": _percentile(a, 50) if have else None,
            f"{prefix}_p99{suffix}": _percentile(a, 99) if have else None,
            f"{prefix}_max{suffix}": float(np.max(a)) if have else None}


class OffsetEstimate(NamedTuple):
    """The clock offset (s, this side's clock minus the peer's), the round trip it comes
    from (s), the bound on its error (delay / 2) and how many round trips it chose among."""

    offset: float
    delay: float
    bound: float
    round_trips: int


def round_trips(t1, t2, t3, t4) -> tuple[np.ndarray, np.ndarray]:
    """Each round trip's ``(offset, delay)`` (module docstring; RFC 5905 section 8)."""
    t1, t2, t3, t4 = (np.asarray(t, dtype=float) for t in (t1, t2, t3, t4))
    return ((t1 - t2) + (t4 - t3)) / 2.0, (t4 - t1) - (t3 - t2)


def clock_offset(t1, t2, t3, t4, window: int = WINDOW) -> OffsetEstimate | None:
    """The offset of the least-delay round trip among the last ``window`` (None: none)."""
    offset, delay = round_trips(t1, t2, t3, t4)
    offset, delay = offset[-window:], delay[-window:]
    if len(delay) == 0:
        return None
    i = int(np.argmin(delay))
    return OffsetEstimate(float(offset[i]), float(delay[i]), float(delay[i]) / 2.0,
                          len(delay))


def offset_track(t1, t2, t3, t4, window: int = WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Per round trip i (in arrival order), ``clock_offset`` of trips i - window + 1 .. i:
    ``(offset, bound)`` arrays, the estimate as it stood after each trip."""
    offset, delay = round_trips(t1, t2, t3, t4)
    n = len(delay)
    if n == 0:
        return offset, delay
    padded = np.concatenate((np.full(window - 1, np.inf), delay))
    windows = np.lib.stride_tricks.sliding_window_view(padded, window)
    pick = np.empty(n, dtype=np.int64)
    rows = max(1, _CHUNK // window)  # argmin copies its (overlapping) rows: a chunk at a time
    for start in range(0, n, rows):
        pick[start:start + rows] = np.argmin(windows[start:start + rows], axis=1)
    pick += np.arange(n) - (window - 1)
    return offset[pick], delay[pick] / 2.0


def check_offset(offset: float, what: str = "offset") -> float:
    """``offset`` (s, this side's clock minus the peer's) as a float; ``ValueError``
    naming ``what`` unless it is finite and at most ``MAX_CLOCK_OFFSET`` either way."""
    if not (isinstance(offset, int | float) and math.isfinite(offset)
            and abs(offset) <= MAX_CLOCK_OFFSET):
        raise ValueError(f"{what} = {offset!r}: must be a finite number of seconds from "
                         f"{-MAX_CLOCK_OFFSET:g} to {MAX_CLOCK_OFFSET:g} (this side's clock "
                         "minus the peer's: 0 for two processes on one machine)")
    return float(offset)


def one_way_delay(send_time, receive_time, offset) -> np.ndarray:
    """``(receive_time - offset) - send_time``: the peer's send time and this side's
    receive time, the offset this side's clock minus the peer's (a number or per packet)."""
    return (np.asarray(receive_time, dtype=float) - offset) - np.asarray(send_time, dtype=float)


def sequence_stats(seq: Sequence[int] | np.ndarray) -> dict[str, float | int | None]:
    """Loss and order from the sequence numbers of the good packets, in arrival order.

    ``lost``: seqs between the smallest and the largest received that never arrived;
    ``received_fraction``: 1 - lost / (largest - smallest + 1) (None: nothing arrived);
    ``loss_burst_mean``, ``loss_burst_max``: the runs of consecutive lost seqs (0 and 0
    when none is lost); ``reordered``: arrivals with a smaller seq than an earlier one's
    (not a duplicate); ``duplicates``: arrivals of a seq already received.
    """
    s = np.asarray(seq, dtype=np.int64)
    if len(s) == 0:
        return {"lost": 0, "received_fraction": None, "loss_burst_mean": None,
                "loss_burst_max": None, "reordered": 0, "duplicates": 0}
    unique, first = np.unique(s, return_index=True)
    duplicates = len(s) - len(unique)
    seen_first = np.zeros(len(s), dtype=bool)
    seen_first[first] = True
    earlier_max = np.maximum.accumulate(np.concatenate(([-1], s[:-1])))
    reordered = int(np.count_nonzero(seen_first & (s < earlier_max)))
    span = int(unique[-1] - unique[0] + 1)
    gaps = np.diff(unique) - 1  # each gap between seqs received is one run of lost ones
    bursts = gaps[gaps > 0]
    lost = int(np.sum(bursts))
    return {"lost": lost, "received_fraction": float(1.0 - lost / span),
            "loss_burst_mean": float(np.mean(bursts)) if len(bursts) else 0.0,
            "loss_burst_max": float(np.max(bursts)) if len(bursts) else 0.0,
            "reordered": reordered, "duplicates": int(duplicates)}


def deadline(durations, tick: float,
             percentiles: Iterable[float] = (1, 5, 50)) -> dict[str, float | int | None]:
    """The loop's ticks against their deadline: ``slack`` = tick - duration (s) per tick.

    ``ticks``; ``deadline_missed``: ticks whose duration exceeded ``tick``, their fraction
    and the longest run of them in a row (``deadline_missed_run_max``); ``slack_min``,
    ``slack_mean``, ``slack_max`` and ``slack_p<p>`` for each p of ``percentiles`` (the
    low ones are the worst ticks).  Non-finite durations (a tick not timed) are left out.
    """
    d = np.asarray(durations, dtype=float)
    d = d[np.isfinite(d)]
    slack = tick - d
    missed = slack < 0
    edges = np.flatnonzero(np.diff(np.concatenate(([0], missed.astype(np.int8), [0]))))
    have = len(d) > 0
    out: dict[str, float | int | None] = {
        "ticks": len(d), "deadline_missed": int(np.count_nonzero(missed)),
        "deadline_missed_fraction": float(np.mean(missed)) if have else None,
        "deadline_missed_run_max": int(np.max(edges[1::2] - edges[::2])) if len(edges) else 0,
        "slack_min": float(np.min(slack)) if have else None,
        "slack_mean": float(np.mean(slack)) if have else None,
        "slack_max": float(np.max(slack)) if have else None}
    for p in percentiles:
        out[f"slack_p{p:g}"] = _percentile(slack, p) if have else None
    return out


class Telemetry:
    """The records of one direction as a run goes, and their ``summary``.

    ``direction``: the direction received, ``"m2s"`` (on the slave side) or ``"s2m"``;
    ``offset``: this side's clock minus the peer's, if known (0 for two processes on one
    Linux machine), else estimated from the round trips (module docstring), ``window``
    of them at a time (a given offset has no ``clock_offset_bound``: None).
    ``add(polled.arrivals)`` after each ``Peer.poll()``,
    ``tick(now, peer.latest(), duration)`` once a tick.
    """

    def __init__(self, direction: str, *, offset: float | None = None, window: int = WINDOW):
        if direction not in DIRECTIONS:
            raise ValueError(f"Telemetry: direction {direction!r}, expected one of "
                             f"{list(DIRECTIONS)}")
        if window < 1:
            raise ValueError(f"Telemetry: window = {window}, expected >= 1")
        if offset is not None:
            offset = check_offset(offset, "Telemetry: offset")
        self.direction, self.offset, self.window = direction, offset, window
        # Per arrival: seq, the peer's send time, local receive time, t1, t2 (NaN: none).
        self._arrivals: list[tuple[int, float, float, float, float]] = []
        # Per tick: time, held seq (-1: none), its send time (NaN), duration (NaN).
        self._ticks: list[tuple[float, int, float, float]] = []

    def add(self, arrivals: Iterable) -> None:
        """Record good arrivals (``Peer.poll().arrivals``, each with ``packet``,
        ``received`` and ``echo_sent``)."""
        nan = math.nan
        for a in arrivals:
            p = a.packet
            t1 = nan if a.echo_sent is None else a.echo_sent
            t2 = nan if p.echo_receive_time is None else p.echo_receive_time
            self._arrivals.append((p.seq, p.send_time, a.received, t1, t2))

    def tick(self, now: float, held=None, duration: float | None = None) -> None:
        """Record a tick at ``now`` (local clock) that used ``held`` (``Peer.latest()``, or
        None before the first packet), and took ``duration`` (s; None if not timed)."""
        d = math.nan if duration is None else float(duration)
        if held is None:
            self._ticks.append((now, -1, math.nan, d))
        else:
            self._ticks.append((now, held.packet.seq, held.packet.send_time, d))

    def arrays(self) -> dict[str, np.ndarray]:
        """The records as arrays: ``seq``, ``send_time``, ``received``, ``t1``, ``t2`` per
        arrival; ``tick_time``, ``tick_seq``, ``tick_send_time``, ``tick_duration`` per tick."""
        a = np.array(self._arrivals, dtype=float).reshape(-1, 5)
        t = np.array(self._ticks, dtype=float).reshape(-1, 4)
        return {"seq": a[:, 0].astype(np.int64), "send_time": a[:, 1], "received": a[:, 2],
                "t1": a[:, 3], "t2": a[:, 4], "tick_time": t[:, 0],
                "tick_seq": t[:, 1].astype(np.int64), "tick_send_time": t[:, 2],
                "tick_duration": t[:, 3]}

    def offsets(self, times) -> tuple[np.ndarray, OffsetEstimate | None]:
        """The offset at each of ``times`` (local clock) and the estimate at the end:
        the given ``offset``, or the track of the round trips received so far (each
        time takes the estimate of the last trip at or before it, the first trip's before
        that); NaN and None when there is neither."""
        return self._offsets(self.arrays())(times)

    def _offsets(self, r: dict[str, np.ndarray]):
        """``offsets`` as a function of the times, the track computed once from ``r``."""
        if self.offset is not None:
            fixed = OffsetEstimate(float(self.offset), math.nan, math.nan, 0)
            return lambda times: (np.full(len(times), fixed.offset), fixed)
        trip = np.isfinite(r["t1"]) & np.isfinite(r["t2"])
        t1, t2, t3, t4 = r["t1"][trip], r["t2"][trip], r["send_time"][trip], r["received"][trip]
        if len(t4) == 0:
            return lambda times: (np.full(len(times), math.nan), None)
        track, _ = offset_track(t1, t2, t3, t4, self.window)
        estimate = clock_offset(t1, t2, t3, t4, self.window)

        def at(times):
            i = np.clip(np.searchsorted(t4, np.asarray(times, dtype=float), side="right") - 1,
                        0, None)
            return track[i], estimate

        return at

    def summary(self, tick: float | None = None) -> dict[str, float | int | None]:
        """Everything as one flat dict (keys per direction <d> where the modelled channel's
        are; ``tick``: the loop's, for ``deadline``'s keys).

        The channel's: ``received_fraction_<d>``, ``loss_burst_mean_<d>``,
        ``loss_burst_max_<d>``; ``stale_drops_<d>``: packets that arrived but were never
        the one a tick held; ``delay_mean_<d>``, ``_p50_``, ``_p99_``, ``_max_``: the age
        at use, over the ticks holding a packet.  The bridge's: ``packets_<d>`` (good
        arrivals), ``lost_<d>``, ``reordered_<d>``, ``duplicates_<d>``,
        ``fresh_fraction_<d>`` (ticks that got a newer packet than the tick before),
        ``ticks_empty_<d>`` (ticks before the first packet), ``one_way_delay_mean_<d>``,
        ``_p50_``, ``_p99_``, ``_max_`` (per packet, its first arrival),
        ``clock_offset``, ``clock_offset_bound``, ``round_trips``, ``round_trip_min``,
        ``round_trip_p50`` (s), and with ``tick`` the ``deadline`` keys.
        """
        d, r = self.direction, self.arrays()
        seqs = sequence_stats(r["seq"])
        out: dict[str, float | int | None] = {
            f"received_fraction_{d}": seqs["received_fraction"],
            f"loss_burst_mean_{d}": seqs["loss_burst_mean"],
            f"loss_burst_max_{d}": seqs["loss_burst_max"]}
        unique, first = np.unique(r["seq"], return_index=True)
        held = r["tick_seq"]
        out[f"stale_drops_{d}"] = int(np.count_nonzero(~np.isin(unique, held)))
        offsets = self._offsets(r)
        offset_ticks, estimate = offsets(r["tick_time"])
        kept = held >= 0
        age = (r["tick_time"] - offset_ticks - r["tick_send_time"])[kept]
        out.update(_stats("delay", age[np.isfinite(age)], f"_{d}"))
        out.update({f"packets_{d}": len(r["seq"]), f"lost_{d}": seqs["lost"],
                    f"reordered_{d}": seqs["reordered"], f"duplicates_{d}": seqs["duplicates"]})
        previous = np.concatenate(([-1], held[:-1]))
        out[f"fresh_fraction_{d}"] = float(np.mean(held != previous)) if len(held) else None
        out[f"ticks_empty_{d}"] = int(np.count_nonzero(~kept))
        offset_packets, _ = offsets(r["received"][first])
        owd = one_way_delay(r["send_time"][first], r["received"][first], offset_packets)
        out.update(_stats("one_way_delay", owd[np.isfinite(owd)], f"_{d}"))
        trip = np.isfinite(r["t1"]) & np.isfinite(r["t2"])
        _, rtt = round_trips(r["t1"][trip], r["t2"][trip], r["send_time"][trip],
                             r["received"][trip])
        bound = estimate.bound if estimate and math.isfinite(estimate.bound) else None
        out.update({"clock_offset": estimate.offset if estimate else None,
                    "clock_offset_bound": bound,
                    "round_trips": len(rtt),
                    "round_trip_min": float(np.min(rtt)) if len(rtt) else None,
                    "round_trip_p50": _percentile(rtt, 50) if len(rtt) else None})
        if tick is not None:
            out.update(deadline(r["tick_duration"], tick))
        return out
