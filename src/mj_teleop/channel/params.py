"""One direction of the channel as numbers (``LinkParams``), and the links made from them.

``make_link(params)`` is a ``ConstantLink`` for the paper's channel (a
constant delay, no loss, a packet every tick) and a ``Link`` of the network's
models otherwise; ``make_channel`` makes both directions.  The scene's
``[channel]`` keys become ``LinkParams`` in ``mj_teleop.scene.blocks``.
Pure Python and numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mj_teleop.channel.delay import MODELS, ConstantDelay, JitterDelay, TraceDelay
from mj_teleop.channel.link import BLOCK, ConstantLink, Link
from mj_teleop.channel.loss import BernoulliLoss, GilbertElliott
from mj_teleop.channel.streams import streams

__all__ = ["DIRECTIONS", "DIRECTION_LABELS", "MAX_DELAY", "PACKET_BYTES", "TO_MASTER",
           "TO_SLAVE", "LinkParams", "link_value", "make_channel", "make_link"]

#: The direction ids (they mirror T1, T2).
TO_SLAVE, TO_MASTER = 1, 2
#: Each direction's short name, as in the trajectory's columns (delay_m2s, ...).
DIRECTIONS = {TO_SLAVE: "m2s", TO_MASTER: "s2m"}
#: Each direction in words, for messages.
DIRECTION_LABELS = {TO_SLAVE: "master→slave", TO_MASTER: "slave→master"}
#: The longest delay (s) a scene may give a direction (T1, T2, a jitter's scale) and the
#: analysis may take (``analysis.delays``): beyond it no arm or network means anything.
MAX_DELAY = 1e4
#: Bytes one packet in flight takes in the constant channel's FIFO (a tuple of a few
#: floats and its slot; measured about 150 for smc's three fields): the channel's memory.
PACKET_BYTES = 200


def link_value(cfg: Any, key: str, direction: int) -> Any:
    """The value of [channel] ``key`` for one direction (TO_SLAVE or TO_MASTER)."""
    v = getattr(cfg, key)
    return v[direction - 1] if isinstance(v, tuple) else v


@dataclass(frozen=True)
class LinkParams:
    """One direction of the channel, as numbers (``mj_teleop.scene.blocks.link_params`` makes
    them from a scene's ``[channel]``).

    ``T``: the constant part of the delay (control ticks); ``dt``: the control tick (s);
    ``model``, ``distribution``, ``jitter``, ``shape``, ``loss``, ``ge_*``,
    ``packet_period``: as the ``[channel]`` keys (module docstring); ``trace``: the
    delay trace's (send times, delays) arrays for ``model = "trace"``; ``seed`` and
    ``direction`` (``TO_SLAVE``, ``TO_MASTER``) pick its random streams.  The keys have
    no defaults here: a scene's ``[channel]`` (``scene.schema.ChannelConfig``) is where a
    default lives.
    """

    T: int
    dt: float
    model: str
    distribution: str
    jitter: float
    shape: float
    loss: float
    ge_p: float
    ge_r: float
    ge_loss_good: float
    ge_loss_bad: float
    packet_period: int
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


def make_link(p: LinkParams, initial: Any = None, block: int = BLOCK) -> ConstantLink | Link:
    """One direction of the channel.

    The constant model without loss and with a packet every tick is a
    ``ConstantLink``; anything else a ``Link``.
    """
    if p.constant:
        return ConstantLink(p.T, initial)
    rngs = streams(p.seed, p.direction)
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
                 slave0: Any = None, block: int = BLOCK
                 ) -> tuple[ConstantLink | Link, ConstantLink | Link]:
    """Both directions: ``links`` = (master→slave, slave→master) params.

    ``master0``/``slave0`` are what each receiver holds before the first packet
    arrives (the sender's state before the run).
    """
    return make_link(links[0], master0, block), make_link(links[1], slave0, block)
