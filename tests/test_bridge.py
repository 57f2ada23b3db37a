"""The bridge: the datagram's bytes against its documented table, every refusal, fuzzed
bytes, two Peers over loopback (newest, reordering, the clock offset, a flood), the
telemetry against hand-computed cases, and the example peer.

Loopback (127.0.0.1) and ephemeral ports only; nothing is timed except to bound a
loop that waits for a datagram.
"""

from __future__ import annotations

import importlib.util
import json
import math
import random
import re
import socket
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from mj_teleop.bridge import (
    DIRECTIONS,
    HEADER_SIZE,
    LAYOUT,
    MAX_JOINTS,
    Arrival,
    Fate,
    Packet,
    Peer,
    PeerError,
    Reason,
    Received,
    Telemetry,
    clock_offset,
    deadline,
    decode,
    encode,
    layout_table,
    offset_track,
    one_way_delay,
    parse_address,
    round_trips,
    sequence_stats,
    size,
)

ROOT = Path(__file__).resolve().parents[1]
LOOPBACK = "127.0.0.1"
DISCARD = (LOOPBACK, 9)  # a placeholder peer, replaced with set_peer


def wait_for(peer: Peer, count: int, bound: float = 2.0, **poll) -> list:
    """Poll until ``count`` good packets have arrived (or ``bound`` s have passed)."""
    got, end = [], time.monotonic() + bound
    while len(got) < count and time.monotonic() < end:
        got.extend(peer.poll(**poll).arrivals)
    return got


@pytest.fixture
def pair():
    """Two Peers of one joint on ephemeral loopback ports, each the other's peer."""
    a = Peer((LOOPBACK, 0), DISCARD, joints=1)
    b = Peer((LOOPBACK, 0), a.address, joints=1)
    a.set_peer(b.address)
    yield a, b
    a.close()
    b.close()


# --- the datagram -------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 7])
def test_encode_decode_round_trip(n):
    rng = np.random.default_rng(n)
    x, v, f = rng.normal(size=(3, n))
    data = encode(41, 12.5, x, v, f, echo=(17, 12.25), master=True)
    assert len(data) == size(n) == HEADER_SIZE + 24 * n
    p = decode(data, n)
    assert isinstance(p, Packet)
    assert (p.seq, p.send_time, p.echo_seq, p.echo_receive_time, p.master, p.joints) == (
        41, 12.5, 17, 12.25, True, n)
    assert p.x.tolist() == x.tolist() and p.v.tolist() == v.tolist()
    assert p.f_hat.tolist() == f.tolist()  # float64 end to end: bit for bit
    q = decode(encode(0, 0.0, x, v, f), n)
    assert (q.echo_seq, q.echo_receive_time, q.master) == (None, None, False)
    if n == 1:  # a controller's received packet: floats for one joint
        assert p.state == (float(x[0]), float(v[0]), float(f[0]))
        assert isinstance(p.state.x, float)
        assert decode(encode(3, 1.0, 0.5, -0.5, 2.0), 1).state == (0.5, -0.5, 2.0)
    else:
        assert p.state.x is p.x
    with pytest.raises(ValueError, match="read-only"):
        p.x[0] = 1.0


def test_the_bytes_are_the_documented_table():
    # A two-joint packet built field by field from the module docstring's table.
    expected = (b"MJTP" + struct.pack("<B", 1) + struct.pack("<B", 1)
                + struct.pack("<B", 0b11) + struct.pack("<B", 2)
                + struct.pack("<I", 0x01020304) + struct.pack("<I", 7)
                + struct.pack("<d", 1.5) + struct.pack("<d", -2.25)
                + struct.pack("<2d", 0.1, 0.2) + struct.pack("<2d", -1.0, 3.0)
                + struct.pack("<2d", 1e-3, -1e3))
    got = encode(0x01020304, 1.5, [0.1, 0.2], [-1.0, 3.0], [1e-3, -1e3], echo=(7, -2.25),
                 master=True)
    assert got == expected
    assert got[8:12] == bytes([4, 3, 2, 1])  # little-endian
    # The table's offsets, evaluated for n, are where the fields are.
    n = 2
    offsets = {f: eval(o.replace("n", "*n"), {"n": n}) for o, _, f, _ in LAYOUT}  # noqa: S307
    assert offsets == {"magic": 0, "version": 4, "kind": 5, "flags": 6, "joints": 7,
                       "seq": 8, "echo_seq": 12, "send_time": 16, "echo_receive_time": 24,
                       "x": 32, "v": 48, "f_hat": 64}
    assert struct.unpack_from("<2d", got, offsets["v"]) == (-1.0, 3.0)
    assert size(n) == offsets["f_hat"] + 8 * n == len(got)


def test_the_packet_reference_shows_the_layout_table():
    text = (ROOT / "docs" / "reference" / "udp-packet.md").read_text(encoding="utf-8")
    assert layout_table() in text


def _valid(n=2, **kw) -> bytearray:
    return bytearray(encode(5, 1.0, [0.0] * n, [0.0] * n, [0.0] * n, echo=(1, 0.5), **kw))


def _patched(offset: int, fmt: str, value, n=2) -> bytes:
    data = _valid(n)
    struct.pack_into(fmt, data, offset, value)
    return bytes(data)


@pytest.mark.parametrize(("data", "reason"), [
    (b"", Reason.SHORT),
    (bytes(_valid())[:HEADER_SIZE - 1], Reason.SHORT),
    (bytes(_valid())[:-1], Reason.SHORT),
    (bytes(_valid()) + b"\0", Reason.LONG),
    (_patched(0, "4s", b"MJTQ"), Reason.MAGIC),
    (_patched(4, "<B", 2), Reason.VERSION),
    (_patched(4, "<B", 0), Reason.VERSION),
    (_patched(5, "<B", 2), Reason.KIND),
    (_patched(6, "<B", 0b101), Reason.FLAGS),
    (_patched(7, "<B", 3), Reason.JOINTS),
    (bytes(_valid(3)), Reason.JOINTS),
], ids=["empty", "header", "short", "long", "magic", "version", "version0", "kind",
        "flags", "joints_byte", "joints_size"])
def test_each_refusal_has_its_reason(data, reason):
    assert decode(data, 2) is reason


def test_the_side_is_checked_when_asked():
    master, slave = bytes(_valid(master=True)), bytes(_valid())
    assert isinstance(decode(master, 2, from_master=True), Packet)
    assert decode(master, 2, from_master=False) is Reason.SIDE
    assert decode(slave, 2, from_master=True) is Reason.SIDE
    assert isinstance(decode(slave, 2), Packet) and isinstance(decode(master, 2), Packet)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_value_anywhere_is_refused(bad):
    n = 2
    positions = [16, 24] + [HEADER_SIZE + 8 * i for i in range(3 * n)]  # times, fields
    for offset in positions:
        assert decode(_patched(offset, "<d", bad, n), n) is Reason.NONFINITE, offset
    assert isinstance(decode(bytes(_valid(n)), n), Packet)


def test_encode_refuses_what_decode_would():
    with pytest.raises(ValueError, match="f_hat not finite"):
        encode(0, 0.0, 1.0, 2.0, math.nan)
    with pytest.raises(ValueError, match="send_time/echo not finite"):
        encode(0, math.inf, 1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match=r"\[2, 1, 1\] values"):
        encode(0, 0.0, [1.0, 2.0], 0.0, 0.0)
    with pytest.raises(ValueError, match=f"1 to {MAX_JOINTS}"):
        encode(0, 0.0, np.zeros(256), np.zeros(256), np.zeros(256))
    with pytest.raises(ValueError, match="seq -1"):
        encode(-1, 0.0, 1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match="seq 4294967296"):
        encode(2**32, 0.0, 1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match="shape"):
        encode(0, 0.0, np.zeros((2, 2)), 0.0, 0.0)


def test_fuzzed_bytes_never_raise_and_are_counted():
    rng = random.Random(20240)
    outcomes: dict[object, int] = {}
    n = 2
    valid = bytes(_valid(n))
    for k in range(20000):
        if k % 2:  # random bytes, some of them with the right magic and length
            length = rng.choice([rng.randrange(0, 2 * len(valid)), len(valid)])
            data = bytearray(rng.randbytes(length))
            if rng.random() < 0.5 and length >= 8:
                data[0:8] = valid[0:8]
        else:  # a valid packet with a few bytes changed, cut or extended
            data = bytearray(valid)
            for _ in range(rng.randrange(1, 4)):
                data[rng.randrange(len(data))] = rng.randrange(256)
            if rng.random() < 0.1:
                data = data[:rng.randrange(len(data))]
            elif rng.random() < 0.1:
                data += rng.randbytes(rng.randrange(1, 9))
        got = decode(bytes(data), n)
        key = "packet" if isinstance(got, Packet) else got
        assert key == "packet" or isinstance(key, Reason)
        outcomes[key] = outcomes.get(key, 0) + 1
    assert sum(outcomes.values()) == 20000
    for key in ("packet", Reason.SHORT, Reason.LONG, Reason.MAGIC, Reason.VERSION,
                Reason.JOINTS, Reason.NONFINITE):
        assert outcomes.get(key, 0) > 0, (key, outcomes)


# --- two Peers over loopback --------------------------------------------------------


def test_two_peers_exchange_and_hold_the_newest(pair):
    a, b = pair
    assert b.latest() is None
    for k in range(3):
        assert a.send(0.1 * k, 1.0, -0.5) == k
    got = wait_for(b, 3)
    assert [g.packet.seq for g in got] == [0, 1, 2]
    assert all(g.fate is Fate.NEWEST for g in got)
    assert got[0].echo_sent is None  # a had received nothing: no round trip yet
    held = b.latest()
    assert held.packet.seq == 2 and held.packet.state == (0.2, 1.0, -0.5)
    assert held.received == got[-1].received and held.age >= 0
    # b's reply echoes a's packet 2 and its arrival on b's clock.
    b.send(np.float64(0.3), 0.0, 0.0)
    back = wait_for(a, 1)
    assert back[0].packet.echo_seq == 2
    assert back[0].packet.echo_receive_time == held.received
    assert back[0].echo_sent is not None  # a remembers when it sent packet 2
    assert b.stats.as_dict()["accepted"] == 3 and a.stats.sent == 3 and b.stats.lost == 0


def test_reordering_duplicates_and_gaps_are_counted():
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.bind((LOOPBACK, 0))
    with Peer((LOOPBACK, 0), raw.getsockname(), joints=1) as b:
        order = [0, 1, 5, 3, 3, 5, 4]
        for s in order:
            raw.sendto(encode(s, float(s), float(s), 0.0, 0.0), b.address)
        got = wait_for(b, len(order))
        assert [g.packet.seq for g in got] == order
        assert [g.fate for g in got] == [Fate.NEWEST, Fate.NEWEST, Fate.NEWEST, Fate.LATE,
                                        Fate.DUPLICATE, Fate.DUPLICATE, Fate.LATE]
        assert b.latest().packet.seq == 5  # 3 and 4 arrived after 5: never held
        st = b.stats
        assert (st.reordered, st.duplicates, st.lost) == (2, 2, 1)  # 2 never came
        # The same counts, computed from the arrivals in one go.
        s = sequence_stats(order)
        assert (s["reordered"], s["duplicates"], s["lost"]) == (2, 2, 1)
        assert s["received_fraction"] == 5 / 6 and s["loss_burst_max"] == 1.0
    raw.close()


def test_a_peer_that_restarts_its_sequence_is_followed():
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.bind((LOOPBACK, 0))
    with Peer((LOOPBACK, 0), raw.getsockname(), joints=1) as b:
        for seq, sent in [(5000, 10.0), (10, 9.0), (0, 11.0), (1, 11.1)]:
            raw.sendto(encode(seq, sent, sent, 0.0, 0.0), b.address)
        got = wait_for(b, 4)
        # 10 was sent before 5000: merely late.  0 was sent after it: a new sequence.
        assert [g.fate for g in got] == [Fate.NEWEST, Fate.LATE, Fate.NEWEST, Fate.NEWEST]
        assert b.latest().packet.seq == 1 and b.stats.restarts == 1
        assert b.stats.lost == 0 and b.stats.reordered == 1
    raw.close()


def test_other_senders_and_the_wrong_side_are_dropped():
    raw, stranger = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    raw.bind((LOOPBACK, 0))
    with Peer((LOOPBACK, 0), raw.getsockname(), joints=1, master=False) as slave:
        good, wrong = encode(0, 0.0, 1.0, 0.0, 0.0, master=True), encode(1, 0.0, 1.0, 0.0, 0.0)
        stranger.sendto(good, slave.address)
        raw.sendto(wrong, slave.address)
        raw.sendto(b"junk", slave.address)
        raw.sendto(good, slave.address)
        got = wait_for(slave, 1)
        assert len(got) == 1 and got[0].packet.master
        end = time.monotonic() + 2
        while slave.stats.received < 4 and time.monotonic() < end:
            slave.poll()
        d = slave.stats.dropped
        assert (d[Reason.SOURCE], d[Reason.SIDE], d[Reason.SHORT]) == (1, 1, 1)
        assert slave.stats.received == 4 and slave.stats.accepted == 1
    raw.close()
    stranger.close()


def test_random_datagrams_through_a_peer_are_all_counted():
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.bind((LOOPBACK, 0))
    rng = random.Random(7)
    with Peer((LOOPBACK, 0), raw.getsockname(), joints=2) as b:
        sent = 0
        for _ in range(20):  # in batches the receive queue holds
            for _ in range(100):
                data = bytearray(_valid(2))
                data[rng.randrange(len(data))] = rng.randrange(256)
                raw.sendto(bytes(data), b.address)
                sent += 1
            end = time.monotonic() + 2
            while b.stats.received < sent and time.monotonic() < end:
                b.poll()
        st = b.stats
        assert st.received == sent
        assert st.accepted + sum(st.dropped.values()) == sent
    raw.close()


def test_the_clock_offset_is_recovered_within_the_round_trip():
    shift = 0.25
    a = Peer((LOOPBACK, 0), DISCARD, joints=1)
    b = Peer((LOOPBACK, 0), a.address, joints=1, clock=lambda: time.monotonic() + shift)
    a.set_peer(b.address)
    seen_a, seen_b = Telemetry("s2m"), Telemetry("m2s")
    with a, b:
        for _ in range(30):  # ping-pong: each arrival echoes the other's last packet
            a.send(0.0, 0.0, 0.0)
            seen_b.add(wait_for(b, 1))
            b.send(0.0, 0.0, 0.0)
            seen_a.add(wait_for(a, 1))
    for tel, truth in ((seen_a, -shift), (seen_b, shift)):
        r = tel.arrays()
        trip = np.isfinite(r["t1"])
        est = clock_offset(r["t1"][trip], r["t2"][trip], r["send_time"][trip],
                           r["received"][trip])
        assert est is not None and est.round_trips >= 20
        # Every stamp is read before its send or after its receive, so the error is at
        # most half the round trip (packet.py's bound), and so within the round trip.
        assert abs(est.offset - truth) <= est.bound + 1e-9
        assert abs(est.offset - truth) <= est.delay
        s = tel.summary()
        assert s["clock_offset"] == est.offset and s["round_trips"] == trip.sum()
        assert s["round_trip_min"] == est.delay


def test_a_flood_is_drained_in_bounded_chunks_and_a_good_packet_still_arrives(pair):
    a, b = pair
    bound, batches, batch = 64, 100, 1000
    b.max_datagrams = bound
    junk = encode(0, 0.0, 0.0, 0.0, 0.0)
    flood = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    flood.connect(b.address)
    send, reads, firsts = flood.send, [], []
    for _ in range(batches):  # 10^5 datagrams as fast as Python sends them, in batches
        for _ in range(batch):  # each more than the receive queue holds
            send(junk)
        polled = b.poll()
        firsts.append(polled)
        reads.append(polled.read)
        while polled.full:  # then drained in chunks of at most ``bound``
            polled = b.poll()
            reads.append(polled.read)
            assert not polled.arrivals
    # (Typically every batch's first poll is full: the default queue holds some 256.)
    assert max(reads) == bound and sum(p.full for p in firsts) >= 1
    st = b.stats
    assert st.received == sum(reads) == st.dropped[Reason.SOURCE] > bound
    assert st.polls_full >= 1 and st.accepted == 0
    _, kernel_drops = b.backlog()
    if kernel_drops is not None:  # Linux: what the queue could not hold
        assert 0 <= kernel_drops <= batches * batch - st.received
    # The good packet: resent until one is through, since flood datagrams the kernel
    # still held back (its per-CPU backlog, on a loaded machine) may fill the queue again
    # and drop the first.
    got, end = [], time.monotonic() + 5
    while not got and time.monotonic() < end:
        a.send(1.0, 2.0, 3.0)
        got = wait_for(b, 1, bound=0.05)
    assert got and b.latest().packet.state == (1.0, 2.0, 3.0)
    flood.close()


def test_bind_and_address_errors_name_the_address():
    with Peer((LOOPBACK, 0), DISCARD, joints=1) as taken:
        port = taken.address[1]
        with pytest.raises(PeerError, match=rf"listen address 127\.0\.0\.1:{port}: cannot "
                                            r"bind: Address already in use \(EADDRINUSE\)"):
            Peer((LOOPBACK, port), DISCARD, joints=1)
    with pytest.raises(PeerError, match=r"listen address 192\.0\.2\.1:0: cannot bind: .*"
                                        r"EADDRNOTAVAIL"):
        Peer(("192.0.2.1", 0), DISCARD, joints=1)  # TEST-NET-1: no interface has it
    long_label = "a" * 64 + ".invalid"  # refused by the IDNA codec, no DNS asked
    with pytest.raises(PeerError, match=rf"peer address {long_label}:9000: cannot resolve"):
        Peer((LOOPBACK, 0), (long_label, 9000), joints=1)
    with pytest.raises(ValueError, match="joints = 0"):
        Peer((LOOPBACK, 0), DISCARD, joints=0)
    assert issubclass(PeerError, OSError)


def test_addresses_parse_and_refuse():
    assert parse_address("127.0.0.1:9000") == ("127.0.0.1", 9000)
    assert parse_address("[::1]:9001") == ("::1", 9001)
    assert parse_address("sim-host:0") == ("sim-host", 0)
    for bad in ("9000", "host:", ":9000", "host:port", "host:70000"):
        with pytest.raises(ValueError, match=r"--peer .*expected HOST:PORT"):
            parse_address(bad, "--peer")


# --- telemetry ----------------------------------------------------------------------


def test_round_trips_give_the_offset_and_an_error_of_half_the_asymmetry():
    # The peer's clock reads local - 3.0; out 10 ms, back 30 ms, the peer holds 5 ms.
    theta, d_out, d_back, hold = 3.0, 0.010, 0.030, 0.005
    t1 = np.array([100.0, 101.0])
    t2 = t1 + d_out - theta
    t3 = t2 + hold
    t4 = t3 + theta + d_back
    offset, delay = round_trips(t1, t2, t3, t4)
    np.testing.assert_allclose(delay, d_out + d_back, rtol=1e-12)
    np.testing.assert_allclose(offset, theta + (d_back - d_out) / 2, rtol=1e-12)
    # The least-delay trip wins, and the track follows it through its window.
    t1b, t4b = t1.copy(), t4.copy()
    t4b[1] -= 0.020  # the second trip's way back took 10 ms: symmetric
    est = clock_offset(t1b, t2, t3, t4b)
    assert est.delay == pytest.approx(0.020) and est.offset == pytest.approx(theta)
    track, bound = offset_track(t1b, t2, t3, t4b, window=2)
    assert track == pytest.approx([theta + 0.010, theta]) and bound == pytest.approx(
        [0.020, 0.010])
    assert clock_offset([], [], [], []) is None
    assert one_way_delay(t3, t4, theta) == pytest.approx([d_back, d_back])


def test_offset_track_is_the_windowed_least_delay():
    rng = np.random.default_rng(3)
    t1 = np.cumsum(rng.uniform(0.001, 0.002, 200))
    d_out, d_back = rng.exponential(0.003, (2, 200))
    t2 = t1 + d_out + 7.0
    t3 = t2 + 0.0005
    t4 = t3 - 7.0 + d_back
    track, _ = offset_track(t1, t2, t3, t4, window=16)
    offset, delay = round_trips(t1, t2, t3, t4)
    for i in range(200):  # a plain loop, the reference
        lo = max(0, i - 15)
        assert track[i] == offset[lo + int(np.argmin(delay[lo:i + 1]))]


def test_deadline_counts_misses_and_slack():
    d = deadline([0.0002, 0.0011, 0.0013, 0.0005, math.nan, 0.0020], tick=0.001)
    assert d["ticks"] == 5 and d["deadline_missed"] == 3
    assert d["deadline_missed_run_max"] == 2 and d["deadline_missed_fraction"] == 0.6
    assert d["slack_min"] == pytest.approx(-0.001) and d["slack_max"] == pytest.approx(0.0008)
    assert d["slack_p50"] == pytest.approx(-0.0001)  # the 3rd smallest of 5 slacks
    assert deadline([], 0.001)["slack_min"] is None


def test_summary_names_match_the_modelled_channel_metrics():
    from mj_teleop import metrics

    assert DIRECTIONS == metrics.DIRECTIONS

    class NoRun:  # a trajectory with no packets and no ticks: every name, no value
        packets: dict = {}

        def __getitem__(self, key):
            return np.zeros(0)

    channel = set(metrics.channel_metrics(NoRun()))
    for d in DIRECTIONS:
        tel = Telemetry(d, offset=0.0)
        ours = set(tel.summary())
        assert ours & channel == {k for k in channel if k.endswith("_" + d)}
        assert len(ours & channel) == 8  # received_fraction, loss_burst_*, stale, delay_*


def test_summary_of_a_hand_made_run():
    # Packets 0..9 sent every 10 ms on the peer's clock (local - 2.0), each taking 3 ms;
    # 4 is lost, 7 takes 13.5 ms and arrives after 8.  Ticks every 5 ms hold the newest.
    theta = 2.0
    sent = {s: 0.01 * s for s in range(10) if s != 4}
    received = {s: t + theta + (0.0135 if s == 7 else 0.003) for s, t in sent.items()}
    order = sorted(sent, key=received.get)
    assert order == [0, 1, 2, 3, 5, 6, 8, 7, 9]

    def packet(s):
        return decode(encode(s, sent[s], 0.0, 0.0, 0.0), 1)

    tel = Telemetry("m2s", offset=theta)
    tel.add(Arrival(packet(s), received[s], Fate.LATE if s == 7 else Fate.NEWEST, None)
            for s in order)
    ages, fresh, held_seqs, before = [], 0, set(), None
    for k in range(22):
        now = theta + 0.005 * k
        came = [s for s in order if received[s] <= now]
        newest = max(came) if came else None
        tel.tick(now, None if newest is None else Received(packet(newest), 0.0, 0.0),
                 duration=0.0004)
        if newest is not None:
            ages.append(now - (sent[newest] + theta))
            held_seqs.add(newest)
        fresh += newest != before
        before = newest
    s = tel.summary(tick=0.001)
    assert s["received_fraction_m2s"] == 0.9 and s["lost_m2s"] == 1
    assert s["loss_burst_mean_m2s"] == s["loss_burst_max_m2s"] == 1.0
    assert s["reordered_m2s"] == 1 and s["duplicates_m2s"] == 0 and s["packets_m2s"] == 9
    assert s["stale_drops_m2s"] == 9 - len(held_seqs) == 1  # 7 came after 8: never held
    assert s["one_way_delay_p50_m2s"] == pytest.approx(0.003)
    assert s["one_way_delay_max_m2s"] == pytest.approx(0.0135)
    assert s["ticks_empty_m2s"] == 1 and s["fresh_fraction_m2s"] == fresh / 22
    assert s["delay_max_m2s"] == pytest.approx(max(ages))
    assert s["delay_mean_m2s"] == pytest.approx(np.mean(ages))
    assert s["delay_p50_m2s"] == pytest.approx(np.percentile(ages, 50, method="inverted_cdf"))
    assert s["deadline_missed"] == 0 and s["ticks"] == 22
    assert s["clock_offset"] == theta and s["clock_offset_bound"] is None


# --- the example peer ---------------------------------------------------------------


def _example():
    spec = importlib.util.spec_from_file_location("udp_peer", ROOT / "examples" / "udp_peer.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def test_the_example_peer_plays_a_trace(tmp_path, capsys):
    example = _example()
    trace = tmp_path / "leader.csv"
    trace.write_text("t,x1,x2,v1,v2\n0,0,0,1,-1\n10,10,-10,1,-1\n", encoding="utf-8")
    port = _free_port()
    with Peer((LOOPBACK, 0), (LOOPBACK, port), joints=2, master=False) as sim:
        argv = ["--listen", f"{LOOPBACK}:{port}", "--peer", f"{LOOPBACK}:{sim.address[1]}",
                "--joints", "2", "--duration", "0.2", "--rate", "200", "--trace", str(trace)]
        codes: list[int] = []
        runner = threading.Thread(target=lambda: codes.append(example.main(argv)))
        runner.start()
        got = []
        while runner.is_alive():
            arrived = sim.poll().arrivals
            got.extend(arrived)
            for _ in arrived:
                sim.send([0.0, 0.0], [0.0, 0.0], [0.5, -0.5])
            time.sleep(0.0005)
        runner.join()
        report = json.loads(capsys.readouterr().out)
        got.extend(wait_for(sim, report["peer"]["sent"] - len(got)))
    assert codes == [0]
    assert got and [g.packet.seq for g in got] == list(range(report["peer"]["sent"]))
    assert all(g.packet.master for g in got)
    for g in got:  # the ramp x = (t, -t), v = (1, -1)
        x, v = g.packet.x, g.packet.v
        assert x[1] == pytest.approx(-x[0]) and 0 <= x[0] <= 1.0
        assert v.tolist() == [1.0, -1.0] and g.packet.f_hat.tolist() == [0.0, 0.0]
    xs = [g.packet.x[0] for g in got]
    assert xs == sorted(xs)
    assert report["peer"]["sent"] == len(got)
    assert "delay_mean_s2m" in report["network"]


def test_the_example_refuses_bad_flags(tmp_path, capsys):
    example = _example()
    assert example.main(["--rate", "0"]) == 2
    assert example.main(["--listen", "nowhere"]) == 2
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,0\n1,oops\n", encoding="utf-8")
    assert example.main(["--trace", str(bad), "--listen", f"{LOOPBACK}:0"]) == 2
    err = capsys.readouterr().err
    assert "--listen 'nowhere'" in err and re.search(r"bad\.csv:3: not numbers", err)
