"""The communication channel: section 2.2's delays, and a network (issue 10).

    x_m^T(t) = x_m(t - T1),  x_s^T(t) = x_s(t - T2)      (and likewise for ẋ, f̂)

    params.py   LinkParams (one direction, as numbers), make_link, make_channel
    link.py     ConstantLink (the paper's channel), Link (a network), what they record
    delay.py    delay models: constant, jitter (uniform, normal, gamma, pareto), trace
    loss.py     loss models: Bernoulli, Gilbert-Elliott
    streams.py  the seeded random streams, drawn in fixed batches
    traces.py   reading a delay trace (the channel's only I/O)

Pure Python and numpy: no MuJoCo.  The scene's ``[channel]`` keys are checked
by the scene (``scene.validate``) and become ``LinkParams`` in ``scene.blocks``.
"""

from __future__ import annotations

from mj_teleop.channel.delay import (
    DISTRIBUTIONS,
    MODELS,
    ConstantDelay,
    JitterDelay,
    TraceDelay,
    delay_ticks,
    jitter_sampler,
)
from mj_teleop.channel.link import (
    LATE,
    LOST,
    STALE,
    USED,
    ConstantLink,
    Link,
    LinkRecord,
    loss_bursts,
    packet_fates,
)
from mj_teleop.channel.loss import BernoulliLoss, GilbertElliott
from mj_teleop.channel.params import (
    DIRECTION_LABELS,
    DIRECTIONS,
    MAX_DELAY,
    PACKET_BYTES,
    TO_MASTER,
    TO_SLAVE,
    LinkParams,
    link_value,
    make_channel,
    make_link,
)
from mj_teleop.channel.traces import is_shipped_trace, load_delay_trace, trace_path

__all__ = [
    "DIRECTIONS", "DIRECTION_LABELS", "DISTRIBUTIONS", "LATE", "LOST", "MAX_DELAY", "MODELS",
    "PACKET_BYTES", "STALE", "TO_MASTER", "TO_SLAVE", "USED", "BernoulliLoss", "ConstantDelay",
    "ConstantLink", "GilbertElliott", "JitterDelay", "Link", "LinkParams", "LinkRecord",
    "TraceDelay", "delay_ticks", "is_shipped_trace", "jitter_sampler", "link_value",
    "load_delay_trace", "loss_bursts", "make_channel", "make_link", "packet_fates", "trace_path",
]
