"""One side's end of the bridge: a non-blocking UDP socket speaking ``packet``'s datagrams.

``Peer`` sends this side's packets to the other side and, on ``poll()``, drains what
has arrived: each datagram is decoded; a bad one is dropped and counted by its
``Reason``; a good one is stamped on the local clock and kept if it is the newest
by sequence number (the modelled channel's receiver, ``channel.link``: the newest
packet that has arrived, an older one arriving after it dropped as stale).  Each
packet this side sends echoes the newest it has received (its seq and local arrival
time), so both sides can estimate the clock offset (``packet``, "Clock offset";
``telemetry.clock_offset``).

A leader device's driver, wrapped around it (the master side; the simulation
runs ``mj-teleop serve SCENE --side slave`` on port 9000)::

    import time
    from mj_teleop.bridge import Peer

    def drive(device, tick=0.001):
        with Peer(("0.0.0.0", 9001), ("sim-host", 9000), joints=device.joints,
                  master=True) as peer:
            next_tick = time.monotonic()
            while device.running():
                q, qd = device.read()                   # rad, rad/s
                peer.poll()                             # drain what has arrived
                held = peer.latest()                    # the follower's newest packet
                if held is not None and held.age < 0.1:
                    device.render(held.packet.f_hat)    # its estimated contact torque
                else:
                    device.render(0.0)                  # nothing recent: feel nothing
                peer.send(q, qd, device.force_estimate())
                next_tick += tick
                time.sleep(max(0.0, next_tick - time.monotonic()))
            print(peer.stats.as_dict())

``poll()`` reads at most ``max_datagrams`` datagrams a call (4096 by default, or its
argument), so a flood cannot hold the caller's loop: what is left stays in the
kernel's queue for the next call (``Polled.full`` says so; ``backlog()`` gives the
kernel's queued bytes and its drop count where the platform tells them).  A datagram
from any address but the peer's is dropped unread as ``Reason.SOURCE``
(``only_peer=False`` accepts any sender).  Not thread-safe: one thread owns a Peer.
"""

from __future__ import annotations

import enum
import math
import socket
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

from mj_teleop.bridge.packet import MAX_JOINTS, Packet, Reason, decode, encode
from mj_teleop.errors import MjTeleopError, os_error_text

__all__ = ["Arrival", "Fate", "format_address", "free_udp_ports", "parse_address", "Peer",
           "PeerError", "PeerStats", "Polled", "Received"]

#: poll()'s default bound on the datagrams one call reads.
MAX_DATAGRAMS = 4096
#: How many of this side's send times (for the echoes) and of the peer's sequence
#: numbers (for duplicates) are remembered.
WINDOW = 4096
_SEQ_MAX = 2**32 - 1
# Linux's getsockopt(SOL_SOCKET, SO_MEMINFO): u32 [rmem_alloc, rcvbuf, ..., drops].
_SO_MEMINFO, _MEMINFO = 55, struct.Struct("9I")


class PeerError(MjTeleopError, OSError):
    """A socket the bridge could not set up: the message names the address and what the
    system said."""


def parse_address(text: str, what: str = "address") -> tuple[str, int]:
    """``"HOST:PORT"`` (``"[::1]:9000"`` for IPv6) as ``(host, port)``; ``ValueError``
    naming ``what`` (a flag, say) when it is not one.

    >>> parse_address("127.0.0.1:9000"), parse_address("[::1]:9000")
    (('127.0.0.1', 9000), ('::1', 9000))
    """
    host, sep, port = text.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{what} {text!r}: expected HOST:PORT with a port 0 to 65535, "
                         "e.g. 127.0.0.1:9000 or [::1]:9000")
    return host, int(port)


def free_udp_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """``n`` distinct UDP ports free on ``host`` now (each bound to port 0, read, and
    released): for a test or a benchmark that serves on loopback.  Another process may
    take one before it is used."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind((host, 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def format_address(address: tuple) -> str:
    """``(host, port, ...)`` as ``"host:port"`` (``"[host]:port"`` for IPv6).

    >>> format_address(("::1", 9000))
    '[::1]:9000'
    """
    host, port = address[0], address[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


class Fate(enum.IntEnum):
    """What a good packet was on arrival, against the newest held until then."""

    NEWEST = 0      # a larger seq than any before (or a restarted sequence): now the newest
    LATE = 1        # a smaller seq, not seen before (reordered): stale, never held
    DUPLICATE = 2   # a seq already received


class Arrival(NamedTuple):
    """A good packet as it arrived: ``received`` on the local clock; ``echo_sent``: the
    local send time of the packet it echoes (t1 of ``packet``'s round trip), None when it
    echoes nothing or one no longer remembered."""

    packet: Packet
    received: float
    fate: Fate
    echo_sent: float | None


class Polled(NamedTuple):
    """What one ``poll()`` did: ``read`` datagrams read (good or bad), the good ones as
    ``arrivals`` in arrival order, and ``full``: it stopped at its bound, so more may be
    waiting (the next poll reads them)."""

    read: int
    arrivals: tuple[Arrival, ...]
    full: bool


class Received(NamedTuple):
    """``latest()``: the newest packet, when it arrived and its age (s) on the local
    clock (how long it has been held, not its one-way delay: see ``telemetry``)."""

    packet: Packet
    received: float
    age: float


@dataclass
class PeerStats:
    """A Peer's counts since it was made.

    ``sent``: packets sent (``send_failed`` of them refused by the socket, a full send
    buffer or an unreachable network: the peer sees those as lost); ``received``:
    datagrams read; ``accepted``: good packets (of which ``reordered`` arrived after a
    newer one and ``duplicates`` repeated a seq); ``dropped``: refused datagrams by
    ``Reason``; ``lost``: sequence numbers between the first and the newest received
    that never arrived (a late arrival fills its gap; one more than ``WINDOW`` behind
    the newest is counted as reordered only); ``restarts``: packets more than ``WINDOW``
    behind the newest but sent after it (the peer's process began its sequence again:
    such a packet is the newest from then on); ``polls``, ``polls_full``: poll calls, and
    those that stopped at their bound; ``last_send_error``: the text of the last refusal.
    For saying why a peer's datagrams are refused (not in ``as_dict``):
    ``last_joints_refused``, the joint count the last ``JOINTS`` datagram held, and
    ``last_stranger``, the address the last ``SOURCE`` datagram came from.
    """

    sent: int = 0
    send_failed: int = 0
    received: int = 0
    accepted: int = 0
    reordered: int = 0
    duplicates: int = 0
    lost: int = 0
    restarts: int = 0
    polls: int = 0
    polls_full: int = 0
    dropped: dict[Reason, int] = field(default_factory=lambda: dict.fromkeys(Reason, 0))
    last_send_error: str | None = None
    last_joints_refused: int | None = None
    last_stranger: tuple | None = None

    def as_dict(self) -> dict[str, int | str | None]:
        """The counts flat, ``dropped_<reason>`` one a reason (for printing or JSON)."""
        out: dict[str, int | str | None] = {
            k: getattr(self, k) for k in ("sent", "send_failed", "received", "accepted",
                                          "reordered", "duplicates", "lost", "restarts",
                                          "polls", "polls_full")}
        out.update({f"dropped_{r.name.lower()}": n for r, n in self.dropped.items()})
        out["last_send_error"] = self.last_send_error
        return out

    def refusals(self, joints: int, master: bool | None) -> str:
        """Why the datagrams refused were refused, as a sentence ("" when none was): each
        ``Reason`` counted with what it means for a Peer of ``joints`` joints on the
        master side (``master``; None: either side) and what to change."""
        parts = []
        for reason, n in self.dropped.items():
            if n:
                parts.append(f"{n} {_refused(reason, self, joints, master)}")
        if not parts:
            return ""
        total = sum(self.dropped.values())
        return f"{total} datagram{'s' if total != 1 else ''} refused: " + "; ".join(parts)


def _refused(reason: Reason, stats: PeerStats, joints: int, master: bool | None) -> str:
    """What a datagram refused for ``reason`` says of the peer (``PeerStats.refusals``)."""
    if reason is Reason.SIDE:
        if master:
            return ("came from a master (the MASTER flag): both sides are masters; run "
                    "the peer as the slave")
        return ("came from a slave (no MASTER flag): both sides are slaves; run the peer "
                "as the master (its packets with the MASTER flag)")
    if reason is Reason.JOINTS:
        j = stats.last_joints_refused
        return (f"held {j} joint{'' if j == 1 else 's'} where this side's arms have "
                f"{joints}: the peer and the scene differ in joint count")
    if reason is Reason.SOURCE:
        where = format_address(stats.last_stranger) if stats.last_stranger else "elsewhere"
        return (f"came from {where}, not from the peer's address: give the address the "
                "peer sends from as --peer (its listening address)")
    return {Reason.SHORT: "shorter than the datagram's layout",
            Reason.MAGIC: "were not mj-teleop datagrams (no b'MJTP')",
            Reason.VERSION: "were of another version of the datagram",
            Reason.KIND: "were of an unknown kind",
            Reason.FLAGS: "set flags this version does not define",
            Reason.LONG: "longer than the datagram's layout",
            Reason.NONFINITE: "held a NaN or infinite time or field"}[reason]


def _resolve(host: str, port: int, what: str, family: int = 0) -> tuple[int, tuple]:
    try:
        infos = socket.getaddrinfo(host, port, family, socket.SOCK_DGRAM)
    except (OSError, UnicodeError) as exc:
        text = os_error_text(exc) if isinstance(exc, OSError) else str(exc)
        raise PeerError(f"{what} {format_address((host, port))}: cannot resolve the host: "
                        f"{text}") from exc
    return infos[0][0], infos[0][4]


class Peer:
    """This side's UDP end (module docstring): ``send``, ``poll``, ``latest``, ``stats``.

    ``listen``: the (host, port) to bind (port 0: any free one, see ``address``);
    ``peer``: where this side's packets go; ``joints``: n, the joint count both sides
    send; ``clock``: the local monotonic clock (s) that stamps sends and arrivals;
    ``master``: True on the master side (its packets carry the MASTER flag and it
    accepts only packets without it), False on the slave side (the other way round),
    None to say and check neither (the default); ``max_datagrams``: poll's
    default bound; ``only_peer``: drop datagrams from other addresses (``SOURCE``);
    ``rcvbuf``: the receive buffer to ask the kernel for (bytes), or None for its
    default.  Raises ``PeerError`` naming the address when it cannot resolve or bind.
    """

    def __init__(self, listen: tuple[str, int], peer: tuple[str, int], joints: int,
                 clock: Callable[[], float] = time.monotonic, *, master: bool | None = None,
                 max_datagrams: int = MAX_DATAGRAMS, only_peer: bool = True,
                 rcvbuf: int | None = None):
        if not 1 <= joints <= MAX_JOINTS:
            raise ValueError(f"Peer: joints = {joints}, expected 1 to {MAX_JOINTS}")
        if max_datagrams < 1:
            raise ValueError(f"Peer: max_datagrams = {max_datagrams}, expected >= 1")
        self.joints, self.clock, self.master = joints, clock, master
        self.max_datagrams, self.only_peer = max_datagrams, only_peer
        self._from_master = None if master is None else not master
        self.stats = PeerStats()
        family, bind_to = _resolve(*listen, "listen address")
        _, self.peer = _resolve(*peer, "peer address", family)
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            if rcvbuf is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(rcvbuf))
            sock.bind(bind_to)
            sock.setblocking(False)
        except OSError as exc:
            sock.close()
            raise PeerError(f"listen address {format_address(listen)}: cannot bind: "
                            f"{os_error_text(exc)}") from exc
        self._sock = sock
        self._buffer = bytearray(65536)
        self._view = memoryview(self._buffer)
        self._seq = 0
        # This side's send times by seq % WINDOW, and the seq each slot holds.
        self._sent_seq, self._sent_time = [-1] * WINDOW, [0.0] * WINDOW
        # The peer's seqs received, by seq % WINDOW (for duplicates).
        self._seen = [-1] * WINDOW
        self._latest: Packet | None = None
        self._latest_at = math.nan
        self._first: int | None = None

    @property
    def address(self) -> tuple[str, int]:
        """The (host, port) the socket is bound to (the real port when listen's was 0)."""
        return self._sock.getsockname()[:2]

    def set_peer(self, peer: tuple[str, int]) -> None:
        """Send to (and, with ``only_peer``, accept only from) ``peer`` from now on: for two
        Peers on ephemeral ports, each made before it knows the other's; ``PeerError``
        when it does not resolve."""
        _, self.peer = _resolve(*peer, "peer address", self._sock.family)

    def send(self, x, v, f_hat) -> int:
        """Send (x, v, f_hat) (floats for one joint, n values each otherwise), stamped with
        the local clock and echoing the newest packet received; returns its seq.  A socket
        that refuses it (full buffer, no route) is counted in ``stats.send_failed``, not
        raised: the loop goes on and the peer sees a lost packet."""
        seq = self._seq
        if seq > _SEQ_MAX:
            raise OverflowError(f"Peer: sent {seq} packets, the uint32 sequence is spent")
        latest = self._latest
        echo = None if latest is None else (latest.seq, self._latest_at)
        now = float(self.clock())
        data = encode(seq, now, x, v, f_hat, echo=echo, master=bool(self.master))
        self._seq = seq + 1
        self._sent_seq[seq % WINDOW] = seq
        self._sent_time[seq % WINDOW] = now
        self.stats.sent += 1
        try:
            self._sock.sendto(data, self.peer)
        except OSError as exc:
            self.stats.send_failed += 1
            self.stats.last_send_error = os_error_text(exc)
        return seq

    def poll(self, max_datagrams: int | None = None) -> Polled:
        """Drain what has arrived, at most ``max_datagrams`` (default: the Peer's) datagrams:
        each decoded, counted, and a good one stamped and kept when it is the newest."""
        bound = self.max_datagrams if max_datagrams is None else max_datagrams
        stats, sock, view, clock = self.stats, self._sock, self._view, self.clock
        arrivals: list[Arrival] = []
        read, full = 0, False
        stats.polls += 1
        for _ in range(bound):
            try:
                nbytes, source = sock.recvfrom_into(self._buffer)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionError:
                # An ICMP error of an earlier send (Windows reports them here): not data.
                continue
            read += 1
            if self.only_peer and source[:2] != self.peer[:2]:
                stats.dropped[Reason.SOURCE] += 1
                stats.last_stranger = source[:2]
                continue
            got = decode(view[:nbytes], self.joints, from_master=self._from_master)
            if isinstance(got, Reason):
                stats.dropped[got] += 1
                if got is Reason.JOINTS:
                    stats.last_joints_refused = view[7]  # the header's joint count
                continue
            arrivals.append(self._arrive(got, clock()))
        else:
            full = True
        stats.received += read
        stats.polls_full += full
        return Polled(read, tuple(arrivals), full)

    def _arrive(self, packet: Packet, now: float) -> Arrival:
        stats, seq = self.stats, packet.seq
        stats.accepted += 1
        slot = seq % WINDOW
        latest = self._latest
        newest = latest.seq if latest is not None else None
        restart = (newest is not None and newest - seq > WINDOW
                   and packet.send_time > latest.send_time)
        if restart:  # far behind yet sent later: the peer began its sequence again
            stats.restarts += 1
            self._seen = [-1] * WINDOW
        if newest is None or seq > newest or restart:
            if newest is not None and not restart:
                stats.lost += seq - newest - 1
            else:
                self._first = seq
            self._latest, self._latest_at = packet, now
            self._seen[slot] = seq
            fate = Fate.NEWEST
        elif self._seen[slot] == seq:
            stats.duplicates += 1
            fate = Fate.DUPLICATE
        else:
            stats.reordered += 1
            if newest - seq < WINDOW and seq > self._first:
                stats.lost -= 1  # it fills a gap counted lost
                self._seen[slot] = seq
            fate = Fate.LATE
        echo_sent = None
        if packet.echo_seq is not None:
            e = packet.echo_seq % WINDOW
            if self._sent_seq[e] == packet.echo_seq:
                echo_sent = self._sent_time[e]
        return Arrival(packet, now, fate, echo_sent)

    def latest(self) -> Received | None:
        """The newest good packet received (largest seq), when it arrived and its age on
        the local clock; None before the first."""
        if self._latest is None:
            return None
        return Received(self._latest, self._latest_at, self.clock() - self._latest_at)

    def backlog(self) -> tuple[int | None, int | None]:
        """``(queued_bytes, kernel_drops)``: the bytes waiting in the socket's receive queue
        (the kernel's accounting, a few hundred bytes a datagram, released in batches) and
        the datagrams the kernel dropped because the queue was full; (None, None) where
        the platform does not say (only Linux's SO_MEMINFO is read)."""
        if not sys.platform.startswith("linux"):
            return None, None
        try:
            info = _MEMINFO.unpack(self._sock.getsockopt(socket.SOL_SOCKET, _SO_MEMINFO,
                                                         _MEMINFO.size))
        except (OSError, struct.error):
            return None, None
        return info[0], info[8]

    def close(self) -> None:
        """Close the socket (again: nothing)."""
        self._sock.close()

    def __enter__(self) -> Peer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"Peer(listen={format_address(self.address) if self._sock.fileno() >= 0 else '-'}"
                f", peer={format_address(self.peer)}, joints={self.joints})")
