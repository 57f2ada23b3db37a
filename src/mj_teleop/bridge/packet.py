"""The bridge's datagram: one side's packet for n joints, as fixed little-endian bytes.

A datagram is a 32-byte header and the controller interface's packet fields
(``StatePacket``'s x, v, f_hat of ``controllers.base``), each n float64, in
this order (every number little-endian, no padding; ``LAYOUT`` is this table,
``HEADER_SIZE`` the header's bytes, ``size(n)`` a datagram's):

    offset    type          field              meaning
    0         4 bytes       magic              b"MJTP"
    4         uint8         version            1 (``VERSION``)
    5         uint8         kind               1: a state packet (x, v, f_hat)
    6         uint8         flags              bit 0 ECHO: the echo fields hold a
                                               round trip; bit 1 MASTER: sent by the
                                               master side; other bits 0
    7         uint8         joints             n, 1 to 255
    8         uint32        seq                the sender's sequence number: 0, 1, 2, ...
    12        uint32        echo_seq           seq of the newest packet the sender has
                                               received from the other side (0 without ECHO)
    16        float64       send_time          the sender's monotonic clock (s) at sending
    24        float64       echo_receive_time  the sender's clock (s) when echo_seq
                                               arrived (0.0 without ECHO)
    32        float64[n]    x                  joint positions (rad)
    32 + 8n   float64[n]    v                  joint velocities (rad/s)
    32 + 16n  float64[n]    f_hat              the side's force estimate (N·m)

so a datagram is 32 + 24 n bytes: 56 for one joint, 200 for seven.  Above
n = 60 it no longer fits one Ethernet frame (1472 bytes of UDP payload) and IP
fragments it.

**Clock offset.**  The echo fields make each packet half of an NTP exchange
(RFC 5905, section 8).  Side A sends packet a at t1 (A's clock); B receives it
at t2 (B's clock); B's next packet b, sent at t3 (B's clock, its send_time),
echoes a's seq and t2; A receives b at t4 (A's clock).  Then A has

    offset = ((t1 - t2) + (t4 - t3)) / 2     A's clock minus B's
    delay  = (t4 - t1) - (t3 - t2)           the round trip, B's hold taken off

and B's time s reads s + offset on A's clock.  If the two one-way delays are
d_ab and d_ba (d_ab + d_ba = delay), the estimate's error is (d_ab - d_ba)/2:
zero for symmetric paths, and never more than delay/2.  ``telemetry`` picks the
least-delay round trips, whose error bound is smallest.

``decode`` never raises on bytes: a datagram it refuses gives a ``Reason``.
Pure Python and numpy.
"""

from __future__ import annotations

import enum
import functools
import math
import struct
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["decode", "encode", "Flag", "HEADER_SIZE", "Kind", "LAYOUT", "layout_table",
           "MAGIC", "MAX_JOINTS", "Packet", "Reason", "size", "State", "VERSION"]

MAGIC = b"MJTP"
VERSION = 1
#: The largest joint count the header's uint8 holds.
MAX_JOINTS = 255
#: The header's struct: magic, version, kind, flags, joints, seq, echo_seq, send_time,
#: echo_receive_time.
_HEADER = struct.Struct("<4sBBBBIIdd")
HEADER_SIZE = _HEADER.size
_SEQ_MAX = 2**32 - 1


class Kind(enum.IntEnum):
    """What a datagram carries (its ``kind`` byte)."""

    STATE = 1


class Flag(enum.IntFlag):
    """The ``flags`` byte's bits."""

    ECHO = 1
    MASTER = 2


# The same as plain ints, for decode's hot path (an enum's operators cost a microsecond).
_STATE, _ECHO, _MASTER = int(Kind.STATE), int(Flag.ECHO), int(Flag.MASTER)
_KNOWN_FLAGS = _ECHO | _MASTER


class Reason(enum.IntEnum):
    """Why a datagram was refused.  ``SOURCE`` is the ``Peer``'s (a datagram from an
    address other than its peer's, not decoded); the rest are ``decode``'s, in the
    order it checks them."""

    SHORT = 1       # fewer bytes than the header, or than size(joints)
    MAGIC = 2       # not b"MJTP"
    VERSION = 3     # not VERSION
    KIND = 4        # not a Kind
    FLAGS = 5       # a bit this version does not define
    SIDE = 6        # the MASTER bit says the wrong side sent it
    JOINTS = 7      # joints is not the count expected
    LONG = 8        # more bytes than size(joints)
    NONFINITE = 9   # a time or a field is NaN or infinite
    SOURCE = 10     # (Peer) not from the peer's address


#: The table above, one row a field: (offset, type, field, meaning); offsets of the
#: per-joint fields are in n, the joint count.
LAYOUT: tuple[tuple[str, str, str, str], ...] = (
    ("0", "4 bytes", "magic", 'b"MJTP"'),
    ("4", "uint8", "version", "1"),
    ("5", "uint8", "kind", "1: a state packet (x, v, f_hat)"),
    ("6", "uint8", "flags", "bit 0 ECHO: the echo fields hold a round trip; bit 1 MASTER: "
     "sent by the master side"),
    ("7", "uint8", "joints", "n, 1 to 255"),
    ("8", "uint32", "seq", "the sender's sequence number: 0, 1, 2, ..."),
    ("12", "uint32", "echo_seq", "seq of the newest packet received from the other side"),
    ("16", "float64", "send_time", "the sender's monotonic clock (s) at sending"),
    ("24", "float64", "echo_receive_time", "the sender's clock (s) when echo_seq arrived"),
    ("32", "float64[n]", "x", "joint positions (rad)"),
    ("32 + 8n", "float64[n]", "v", "joint velocities (rad/s)"),
    ("32 + 16n", "float64[n]", "f_hat", "the side's force estimate (N·m)"),
)


def layout_table() -> str:
    """``LAYOUT`` as a Markdown table (the packet reference's, docs/reference/udp-packet.md,
    which a test checks against it)."""
    rows = ["| offset | type | field | meaning |", "|---|---|---|---|"]
    rows += [f"| {o} | {t} | `{f}` | {m} |" for o, t, f, m in LAYOUT]
    return "\n".join(rows)


def size(n: int) -> int:
    """The bytes of a datagram for ``n`` joints: ``HEADER_SIZE + 24 n``.

    >>> size(1), size(7) - size(1)
    (56, 144)
    """
    return HEADER_SIZE + 3 * 8 * n


class State(NamedTuple):
    """The controller interface's packet fields (``StatePacket``'s names and order): floats
    for one joint, arrays of n otherwise."""

    x: float | np.ndarray
    v: float | np.ndarray
    f_hat: float | np.ndarray


@dataclass(frozen=True, eq=False)
class Packet:
    """A decoded datagram.  ``x``, ``v``, ``f_hat``: arrays of n float64 (read-only);
    ``echo_seq`` and ``echo_receive_time`` are None when the sender had received nothing
    (no ECHO flag); ``master``: the master side sent it."""

    seq: int
    send_time: float
    x: np.ndarray
    v: np.ndarray
    f_hat: np.ndarray
    echo_seq: int | None = None
    echo_receive_time: float | None = None
    master: bool = False

    @property
    def joints(self) -> int:
        """n, the joint count."""
        return len(self.x)

    @property
    def state(self) -> State:
        """(x, v, f_hat) as a controller's ``command`` receives them: floats for one joint."""
        if len(self.x) == 1:
            return State(float(self.x[0]), float(self.v[0]), float(self.f_hat[0]))
        return State(self.x, self.v, self.f_hat)


@functools.cache
def _body(n: int) -> struct.Struct:
    """The struct of the 3 n float64 fields after the header."""
    return struct.Struct(f"<{3 * n}d")


def _row(name: str, value) -> tuple[float, ...]:
    if isinstance(value, float | int):
        return (float(value),)
    a = np.asarray(value, dtype=float)
    if a.ndim > 1:
        raise ValueError(f"packet field {name}: shape {a.shape}, expected a float or one "
                         "value a joint")
    return tuple(a.reshape(-1).tolist())


def encode(seq: int, send_time: float, x, v, f_hat, *, echo: tuple[int, float] | None = None,
           master: bool = False) -> bytes:
    """The datagram (module docstring's layout) of one packet.

    ``x``, ``v``, ``f_hat``: a float each for one joint or n values each; ``echo``:
    (echo_seq, echo_receive_time) of the newest packet received from the other side, or
    None before the first.  Raises ``ValueError`` for what ``decode`` would refuse: a seq
    outside uint32, a non-finite value, unequal or bad joint counts.
    """
    rows = _row("x", x), _row("v", v), _row("f_hat", f_hat)
    n = len(rows[0])
    if not 1 <= n <= MAX_JOINTS or len(rows[1]) != n or len(rows[2]) != n:
        raise ValueError(f"packet: x, v, f_hat have {[len(r) for r in rows]} values; "
                         f"expected the same count, 1 to {MAX_JOINTS} (one a joint)")
    if not (isinstance(seq, int | np.integer) and 0 <= seq <= _SEQ_MAX):
        raise ValueError(f"packet seq {seq!r}: expected an integer 0 to {_SEQ_MAX}")
    flags = _MASTER if master else 0
    echo_seq, echo_rx = 0, 0.0
    if echo is not None:
        echo_seq, echo_rx = int(echo[0]), float(echo[1])
        if not 0 <= echo_seq <= _SEQ_MAX:
            raise ValueError(f"packet echo seq {echo_seq}: expected 0 to {_SEQ_MAX}")
        flags |= _ECHO
    values = (float(send_time), echo_rx, *rows[0], *rows[1], *rows[2])
    if not all(map(math.isfinite, values)):
        bad = [name for name, r in zip(("send_time/echo", "x", "v", "f_hat"),
                                       ((values[0], values[1]), *rows), strict=True)
               if not all(map(math.isfinite, r))]
        raise ValueError(f"packet: {', '.join(bad)} not finite; the other side would refuse "
                         "it (Reason.NONFINITE)")
    return _HEADER.pack(MAGIC, VERSION, _STATE, flags, n, int(seq), echo_seq,
                        *values[:2]) + _body(n).pack(*values[2:])


def decode(data: bytes | bytearray | memoryview, n_expected: int, *,
           from_master: bool | None = None) -> Packet | Reason:
    """The ``Packet`` in ``data``, or the ``Reason`` it is refused (never raises on bytes).

    ``n_expected``: the joint count this side was built for; ``from_master``: which side
    must have sent it (None: either).  Checks, in order: at least the header (SHORT),
    magic, version, kind, flags, side, joints, then the length against ``size(joints)``
    (SHORT, LONG) and every time and field finite (NONFINITE).
    """
    if not 1 <= n_expected <= MAX_JOINTS:
        raise ValueError(f"decode: n_expected = {n_expected}, expected 1 to {MAX_JOINTS}")
    length = len(data)
    if length < HEADER_SIZE:
        return Reason.SHORT
    magic, version, kind, flags, n, seq, echo_seq, sent, echo_rx = _HEADER.unpack_from(data)
    if magic != MAGIC:
        return Reason.MAGIC
    if version != VERSION:
        return Reason.VERSION
    if kind != _STATE:
        return Reason.KIND
    if flags & ~_KNOWN_FLAGS:
        return Reason.FLAGS
    master = bool(flags & _MASTER)
    if from_master is not None and master != from_master:
        return Reason.SIDE
    if n != n_expected:
        return Reason.JOINTS
    if length != size(n):
        return Reason.SHORT if length < size(n) else Reason.LONG
    values = _body(n).unpack_from(data, HEADER_SIZE)
    if not (math.isfinite(sent) and math.isfinite(echo_rx) and all(map(math.isfinite, values))):
        return Reason.NONFINITE
    fields = np.array(values).reshape(3, n)
    fields.flags.writeable = False
    echo = flags & _ECHO
    return Packet(seq, sent, fields[0], fields[1], fields[2],
                  echo_seq if echo else None, echo_rx if echo else None, master)
