"""The bridge: one side of the loop over UDP, to a real peer (a leader device's driver)::

    packet.py     the datagram: a fixed little-endian layout for n joints, checked
    peer.py       Peer: a non-blocking UDP socket that sends, drains and keeps the newest
    telemetry.py  what the network did (clock offset, delay, loss, age at use), under
                  the modelled channel's metric names; the loop's deadline slack

It replaces the modelled channel (``mj_teleop.channel``) at the controller
interface: a packet holds ``StatePacket``'s fields (x, v, f_hat) for every joint.
Pure Python and numpy: no MuJoCo, no scene (``mj-teleop serve`` joins them).
"""

from __future__ import annotations

from mj_teleop.bridge.packet import (
    HEADER_SIZE,
    LAYOUT,
    MAGIC,
    MAX_JOINTS,
    VERSION,
    Flag,
    Kind,
    Packet,
    Reason,
    State,
    decode,
    encode,
    layout_table,
    size,
)
from mj_teleop.bridge.peer import (
    Arrival,
    Fate,
    Peer,
    PeerError,
    PeerStats,
    Polled,
    Received,
    format_address,
    free_udp_ports,
    parse_address,
)
from mj_teleop.bridge.telemetry import (
    DIRECTIONS,
    OffsetEstimate,
    Telemetry,
    clock_offset,
    deadline,
    offset_track,
    one_way_delay,
    round_trips,
    sequence_stats,
)

__all__ = [
    "DIRECTIONS", "HEADER_SIZE", "LAYOUT", "MAGIC", "MAX_JOINTS", "VERSION", "Arrival", "Fate",
    "Flag", "Kind", "OffsetEstimate", "Packet", "Peer", "PeerError", "PeerStats", "Polled",
    "Reason", "Received", "State", "Telemetry", "clock_offset", "deadline", "decode", "encode",
    "format_address", "free_udp_ports", "layout_table", "offset_track", "one_way_delay",
    "parse_address", "round_trips", "sequence_stats", "size",
]
